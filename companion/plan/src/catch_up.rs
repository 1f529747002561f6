//! Catching up with a target that got away (pure): while the target is farther than the tracking
//! tolerance, a plan is flown faster along its own path.
//!
//! Why: through real PX4 on the unseen seed 2026, the lost OOD runs end 14–38 m behind a target
//! that moves at 3–5 m/s. All the while, the plans ask for 3.5–4.5 m/s, although the vehicle may fly
//! 7 m/s (docs/results/fcitl_px4_trail_guide, `companion log replay` of OOD 3). The planners are
//! trained and benchmarked on following within 8 m, so they plan at the target's pace. Once behind,
//! the vehicle never closes the gap.
//!
//! What: the plan's geometry is kept (every new waypoint lies on the polyline start → waypoints, so
//! the way round each obstacle is the planner's). Only the timing along it changes: from the start
//! speed, accelerate at `accel` toward `speed`, and brake in time to stop at the path's end. Faster
//! means farther off the plan behind PX4 (its lag turns a speed-up Δv into up to Δv·lag of
//! cross-track error), so the speed-up at a waypoint is at most (its clearance − `floor_m`) / `lag_s`
//! beyond the plan's own speed there: none where the plan grazes its clearance floor, the full
//! speed in the open. The profile never falls behind the plan's own timing, so a plan is never slowed
//! down. Nothing changes while the target is within `beyond_m`.
//!
//! Off by default (`catch_up = false`): in the tracked benchmark on seed 7 it followed better and
//! collided at every lag tried, so it has not been flown (docs/results/fcitl_px4_catch_up).
use crate::safety::clearance::Clearance;
use fafp_types::Vec3;

/// Settings: engaged beyond `beyond_m` from the target (horizontal), up to `speed` (m/s), at `accel`
/// (m/s²), sped up by at most (clearance − `floor_m`) / `lag_s` over the plan's own speed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CatchUp {
    pub beyond_m: f32,
    pub speed: f32,
    pub accel: f32,
    pub floor_m: f32,
    pub lag_s: f32,
}

/// The default `lag_s` (s; method files and `[planning] catch_up_lag_s` change it). Catch-up itself is
/// off by default: at lags 0.25–1.0 s it collided in the tracked benchmark on seed 7
/// (docs/results/fcitl_px4_catch_up).
pub const CATCH_UP_LAG_S: f32 = 0.5;

/// Acceleration along the path while catching up (m/s²): well inside PX4's MPC_ACC_HOR (3 m/s²)
/// and the missions' 5 m/s², so the vehicle can fly what it is sent.
pub const CATCH_UP_ACCEL: f32 = 2.0;

impl CatchUp {
    /// `traj` = H waypoints at k·dt (k = 1..H) after the start `p0` moving at `v0`; `target` = the
    /// target's current position and `model` the obstacles, in the same frame.
    pub fn apply(&self, traj: Vec<Vec3>, p0: Vec3, v0: Vec3, dt: f32, target: Vec3, model: &dyn Clearance) -> Vec<Vec3> {
        if (target - p0).xy().norm() <= self.beyond_m || traj.is_empty() || !(dt > 0.0 && self.speed > 0.0 && self.accel > 0.0 && self.lag_s > 0.0) {
            return traj;
        }
        let clearance = |q: &Vec3| model.nearest(q).map_or(f32::INFINITY, |(d, _)| d);
        retime(&traj, p0, v0.norm(), dt, self, &clearance)
    }
}

/// `traj` retimed along its own path as [`CatchUp`] says, from start speed `v0`; `clearance` = the
/// distance from a point to the nearest obstacle.
pub fn retime(traj: &[Vec3], p0: Vec3, v0: f32, dt: f32, c: &CatchUp, clearance: &dyn Fn(&Vec3) -> f32) -> Vec<Vec3> {
    // Cumulative arc length of p0, traj[0], traj[1], …
    let mut along = Vec::with_capacity(traj.len() + 1);
    along.push(0.0f32);
    let mut prev = p0;
    for q in traj {
        let l = along[along.len() - 1] + (q - prev).norm();
        along.push(l);
        prev = *q;
    }
    let total = along[along.len() - 1];
    if !total.is_finite() || total <= 1e-6 {
        return traj.to_vec();
    }
    let point_at = |s: f32| -> Vec3 {
        let s = s.clamp(0.0, total);
        // First vertex at or beyond s (along[0] = 0 ≤ s).
        let j = along.partition_point(|&l| l < s).max(1);
        let (a, b) = (if j == 1 { p0 } else { traj[j - 2] }, traj[j - 1]);
        let seg = along[j] - along[j - 1];
        if seg <= 1e-9 {
            b
        } else {
            a + (b - a) * ((s - along[j - 1]) / seg)
        }
    };
    let (mut s, mut v) = (0.0f32, v0.max(0.0));
    let mut out = Vec::with_capacity(traj.len());
    for k in 0..traj.len() {
        let planned = along[k + 1];
        let v_plan = (planned - along[k]) / dt;
        // The fastest v from which, after this step, the rest of the path still suffices to stop:
        // v·dt + v²/(2a) ≤ remaining.
        let ad = c.accel * dt;
        let brake = -ad + (ad * ad + 2.0 * c.accel * (total - s).max(0.0)).sqrt();
        let mut next = (v + ad).min(c.speed).min(brake).max(0.0);
        // No faster than the plan by more than the clearance there allows.
        let slack = (clearance(&point_at(s + next * dt)) - c.floor_m).max(0.0);
        next = next.min(v_plan + slack / c.lag_s);
        s += next * dt;
        v = next;
        if s < planned {
            // Never behind the plan: take its timing and its speed.
            s = planned;
            v = v_plan;
        }
        s = s.min(total);
        out.push(point_at(s));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::safety::clearance::{build, Geometry};

    fn line(n: usize, step: f32) -> Vec<Vec3> {
        (1..=n).map(|k| Vec3::new(k as f32 * step, 0.0, 0.0)).collect()
    }

    #[test]
    fn near_the_target_nothing_changes() {
        let c = CatchUp { beyond_m: 8.0, speed: 7.0, accel: 2.0, floor_m: 0.8, lag_s: 0.5 };
        let plan = line(20, 0.6);
        assert_eq!(c.apply(plan.clone(), Vec3::zeros(), Vec3::new(3.0, 0.0, 0.0), 0.2, Vec3::new(7.9, 0.0, 0.0), build(&[], -10.0, Geometry::default()).as_ref()), plan);
    }

    #[test]
    fn far_from_the_target_the_plan_speeds_up_on_its_own_path_and_stops_at_its_end() {
        let c = CatchUp { beyond_m: 8.0, speed: 7.0, accel: 2.0, floor_m: 0.8, lag_s: 0.5 };
        // An L-shaped path at 3 m/s: 10 steps east, then 30 north.
        let mut plan: Vec<Vec3> = (1..=10).map(|k| Vec3::new(0.6 * k as f32, 0.0, 0.0)).collect();
        plan.extend((1..=30).map(|k| Vec3::new(6.0, 0.6 * k as f32, 0.0)));
        let out = c.apply(plan.clone(), Vec3::zeros(), Vec3::new(3.0, 0.0, 0.0), 0.2, Vec3::new(20.0, 0.0, 0.0), build(&[], -10.0, Geometry::default()).as_ref());
        assert_eq!(out.len(), plan.len());
        // Distance along the path.
        let along = |q: &Vec3| if q.y.abs() < 1e-4 { q.x } else { 6.0 + q.y };
        let mut prev = 0.0;
        let mut speeds = vec![];
        for q in &out {
            // On the path: on the east leg (y = 0) or the north leg (x = 6).
            assert!(q.y.abs() < 1e-4 || (q.x - 6.0).abs() < 1e-4, "{q:?} off the path");
            speeds.push((along(q) - prev) / 0.2);
            prev = along(q);
        }
        // Accelerates from 3 m/s at ≤ 2 m/s², never above 7 m/s, never slower than the plan's 3 m/s
        // until it brakes for the end, and ends at the plan's end.
        assert!(speeds.iter().all(|&v| v <= 7.0 + 1e-3), "{speeds:?}");
        assert!(speeds.windows(2).all(|w| (w[1] - w[0]).abs() <= 2.0 * 0.2 + 1e-3), "{speeds:?}");
        assert!(speeds.iter().cloned().fold(0.0, f32::max) > 6.0, "{speeds:?}");
        assert!((out[out.len() - 1] - plan[plan.len() - 1]).norm() < 1e-4);
        // Farther along the path than the plan at every step.
        assert!(out.iter().zip(&plan).all(|(a, b)| along(a) >= along(b) - 1e-4));
    }

    #[test]
    fn a_plan_that_stops_is_reached_and_held() {
        let c = CatchUp { beyond_m: 8.0, speed: 7.0, accel: 2.0, floor_m: 0.8, lag_s: 0.5 };
        let mut plan = line(5, 0.4);
        plan.extend(std::iter::repeat(Vec3::new(2.0, 0.0, 0.0)).take(10));
        let out = c.apply(plan, Vec3::zeros(), Vec3::zeros(), 0.2, Vec3::new(30.0, 0.0, 0.0), build(&[], -10.0, Geometry::default()).as_ref());
        assert!(out.iter().all(|q| q.x <= 2.0 + 1e-4 && q.y == 0.0));
        assert!((out[out.len() - 1].x - 2.0).abs() < 1e-4);
    }

    #[test]
    fn near_an_obstacle_the_plan_keeps_its_timing() {
        let c = CatchUp { beyond_m: 8.0, speed: 7.0, accel: 2.0, floor_m: 0.8, lag_s: 0.5 };
        let plan = line(30, 0.6);
        // A wall of posts 0.8 m beside the whole path (the clearance floor): no speed-up at all.
        let wall: Vec<Vec3> = (0..60).flat_map(|i| (0..10).map(move |k| Vec3::new(i as f32 * 0.3, 0.8, k as f32 * 0.3))).collect();
        let model = build(&wall, -10.0, Geometry::default());
        let out = c.apply(plan.clone(), Vec3::zeros(), Vec3::new(3.0, 0.0, 0.0), 0.2, Vec3::new(30.0, 0.0, 0.0), model.as_ref());
        assert!(out.iter().zip(&plan).all(|(a, b)| (a - b).norm() < 1e-3), "{out:?}");
        // 1.2 m beside it: at most (1.2 − 0.8) / 0.5 = 0.8 m/s faster than the plan's 3 m/s.
        let wall: Vec<Vec3> = wall.iter().map(|p| Vec3::new(p.x, 1.2, p.z)).collect();
        let model = build(&wall, -10.0, Geometry::default());
        let out = c.apply(plan.clone(), Vec3::zeros(), Vec3::new(3.0, 0.0, 0.0), 0.2, Vec3::new(30.0, 0.0, 0.0), model.as_ref());
        assert_ne!(out, plan);
        let mut prev = 0.0;
        for q in out.iter().take(8) {
            assert!((q.x - prev) / 0.2 <= 3.0 + 0.8 + 0.05, "{out:?}");
            prev = q.x;
        }
    }
}
