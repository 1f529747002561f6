//! A world-frame plan anchored in time: `points[k]` is where to be at `t0 + k·dt` (points[0] is the
//! UAV position the plan started from). Sampled by the streamer at its own clock as the benchmark's
//! tracked execution samples it (`fafp_plan::execution::sample_waypoints`): position piecewise
//! linear, velocity interpolated between segment mid-points.
use fafp_types::Vec3;

#[derive(Clone, Debug, PartialEq)]
pub struct TimedPlan {
    /// Replan counter (monotonic).
    pub seq: u64,
    /// Unix seconds of `points[0]`.
    pub t0: f64,
    pub dt: f64,
    /// Scene ENU.
    pub points: Vec<Vec3>,
    /// Wall seconds the predictor + planner took.
    pub latency_s: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanSample {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
}

impl TimedPlan {
    pub fn end_time(&self) -> f64 {
        self.t0 + self.dt * (self.points.len().saturating_sub(1)) as f64
    }

    /// The plan at time `t`; `None` once it has run out (t past the last waypoint) or is empty.
    /// Times before `t0` read as `t0`.
    pub fn sample(&self, t: f64) -> Option<PlanSample> {
        let n = self.points.len();
        if n == 0 || t > self.end_time() || !(self.dt > 0.0) {
            return None;
        }
        if n == 1 {
            return Some(PlanSample { position: self.points[0], velocity: Vec3::zeros(), acceleration: Vec3::zeros() });
        }
        let (position, velocity, acceleration) = fafp_plan::execution::sample_waypoints(&self.points, self.dt as f32, (t - self.t0) / self.dt);
        Some(PlanSample { position, velocity, acceleration })
    }

    /// The plan's mean acceleration over the `window` s centred on `t` (clipped to the plan):
    /// the change of its velocity across the window over the window. The plan's own acceleration is
    /// its second difference, constant over each 0.2 s step, and on a slow, repaired plan it flips
    /// by several m/s² from step to step; a flight controller flies each flip as a tilt. The plan is
    /// known ahead, so the centred mean does not lag a sustained acceleration as a causal filter
    /// would. `None` for a window ≤ 0 or a plan that has run out.
    pub fn mean_acceleration(&self, t: f64, window: f64) -> Option<Vec3> {
        if !(window > 0.0) {
            return None;
        }
        let (a, b) = ((t - 0.5 * window).max(self.t0), (t + 0.5 * window).min(self.end_time()));
        if !(b - a > 1e-6) {
            return None;
        }
        let (va, vb) = (self.sample(a)?.velocity, self.sample(b)?.velocity);
        Some((vb - va) / (b - a) as f32)
    }

    /// The plan every `dt` s from `from` on, `horizon` s long: (position, velocity, acceleration),
    /// held at the last waypoint (at rest) once the plan has run out; empty for an empty plan.
    pub fn ahead(&self, from: f64, horizon: f64, dt: f64) -> Vec<(Vec3, Vec3, Vec3)> {
        let Some(last) = self.points.last() else { return vec![] };
        let n = if dt > 0.0 { (horizon / dt).ceil().max(0.0) as usize + 1 } else { 1 };
        (0..n).map(|k| match self.sample(from + k as f64 * dt) {
            Some(s) => (s.position, s.velocity, s.acceleration),
            None => (*last, Vec3::zeros(), Vec3::zeros()),
        }).collect()
    }

    pub fn is_finite(&self) -> bool {
        self.points.iter().all(|p| p.iter().all(|x| x.is_finite()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(v: f32, n: usize) -> TimedPlan {
        TimedPlan { seq: 1, t0: 100.0, dt: 0.2, points: (0..n).map(|k| Vec3::new(v * 0.2 * k as f32, 0.0, 2.0)).collect(), latency_s: 0.0 }
    }

    #[test]
    fn constant_velocity_line() {
        let p = line(2.0, 65);
        let s = p.sample(100.5).unwrap();
        assert!((s.position - Vec3::new(1.0, 0.0, 2.0)).norm() < 1e-5);
        assert!((s.velocity - Vec3::new(2.0, 0.0, 0.0)).norm() < 1e-4);
        assert!(s.acceleration.norm() < 1e-3);
        // before t0 reads as t0, after the end: ran out
        assert!((p.sample(99.0).unwrap().position - p.points[0]).norm() < 1e-6);
        assert!(p.sample(p.end_time() + 0.01).is_none());
        assert!(p.sample(p.end_time()).is_some());
        assert!((p.end_time() - 112.8).abs() < 1e-9);
    }

    #[test]
    fn constant_acceleration_is_recovered() {
        let a = 1.5f32;
        let pts = (0..20).map(|k| {
            let t = 0.2 * k as f32;
            Vec3::new(0.5 * a * t * t, 0.0, 0.0)
        });
        let p = TimedPlan { seq: 0, t0: 0.0, dt: 0.2, points: pts.collect(), latency_s: 0.0 };
        for t in [0.7, 1.3, 2.9] {
            let s = p.sample(t).unwrap();
            assert!((s.acceleration.x - a).abs() < 1e-3, "{t}: {:?}", s.acceleration);
            assert!((s.velocity.x - a * t as f32).abs() < 1e-3, "{t}: {:?}", s.velocity);
        }
    }

    #[test]
    fn mean_acceleration_cancels_step_to_step_flips_and_keeps_a_sustained_one() {
        // Hovering with a zig-zag of ±0.04 m: second differences of ±4 m/s² every step.
        let zig = TimedPlan { seq: 0, t0: 0.0, dt: 0.2, points: (0..20).map(|k| Vec3::new(if k % 2 == 0 { 0.0 } else { 0.04 }, 0.0, 2.5)).collect(), latency_s: 0.0 };
        let own = zig.sample(1.0).unwrap().acceleration;
        assert!(own.x.abs() > 1.9, "the plan's own: {own:?}");
        for t in [0.9, 1.0, 1.1, 1.37] {
            let m = zig.mean_acceleration(t, 0.4).unwrap();
            assert!(m.norm() < 1e-4, "{t}: {m:?}");
        }
        // A sustained 1.5 m/s² passes unchanged, and without lag.
        let a = 1.5f32;
        let acc = TimedPlan { seq: 0, t0: 0.0, dt: 0.2, points: (0..20).map(|k| Vec3::new(0.5 * a * (0.2 * k as f32).powi(2), 0.0, 0.0)).collect(), latency_s: 0.0 };
        assert!((acc.mean_acceleration(1.3, 0.4).unwrap().x - a).abs() < 1e-3);
        assert!(acc.mean_acceleration(1.3, 0.0).is_none(), "off");
        assert!(acc.mean_acceleration(acc.end_time() + 1.0, 0.4).is_none(), "ran out");
        // Clipped to the plan near its ends.
        assert!(acc.mean_acceleration(0.0, 0.4).unwrap().x.is_finite());
        assert!(acc.mean_acceleration(acc.end_time(), 0.4).unwrap().x.is_finite());
    }

    #[test]
    fn ahead_samples_then_holds_at_the_end() {
        let p = line(2.0, 11); // 2 s, ends at x = 4
        let a = p.ahead(101.5, 1.0, 0.25);
        assert_eq!(a.len(), 5);
        assert!((a[0].0.x - 3.0).abs() < 1e-5 && (a[0].1.x - 2.0).abs() < 1e-4);
        assert!((a[2].0.x - 4.0).abs() < 1e-5, "the last waypoint at the end: {:?}", a[2]);
        assert!(a[4].0 == *p.points.last().unwrap() && a[4].1 == Vec3::zeros(), "held at rest past it");
        assert!(TimedPlan { seq: 0, t0: 0.0, dt: 0.2, points: vec![], latency_s: 0.0 }.ahead(0.0, 1.0, 0.1).is_empty());
    }

    #[test]
    fn degenerate_plans() {
        assert!(TimedPlan { seq: 0, t0: 0.0, dt: 0.2, points: vec![], latency_s: 0.0 }.sample(0.0).is_none());
        let one = TimedPlan { seq: 0, t0: 0.0, dt: 0.2, points: vec![Vec3::new(1.0, 1.0, 1.0)], latency_s: 0.0 };
        assert_eq!(one.sample(0.0).unwrap().velocity, Vec3::zeros());
        assert!(line(1.0, 2).sample(0.1 + 100.0).is_some());
    }
}
