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
