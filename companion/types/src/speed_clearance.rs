//! A clearance that depends on the speed a waypoint is planned at.
//!
//! Fast: a vehicle behind PX4 strays from its plan more the faster it flies (its lag times its speed),
//! and `companion run`'s collision prevention brakes wherever the vehicle's path ahead comes near an
//! obstacle. A plan that passes a tree at the same clearance at 4 m/s as at 1 m/s therefore either
//! brushes it or is braked beside it. Each waypoint j of a plan flown at speed v_j = |q_j − q_{j−1}| / Δt
//! is given `per_speed_s × max(0, v_j − above_mps)` extra clearance, at most `max_m`.
//!
//! Slow: at a still setpoint PX4 holds the vehicle where its EKF2 believes it is still, and EKF2's
//! velocity estimate is off by 0.2–0.3 m/s, so a hovering vehicle wanders a median 0.44 m (p95 ~1 m)
//! off its setpoint (docs/results/px4_estimator_error). Where the vehicle follows, its own motion
//! dominates and the narrow budget keeps gaps open. Each waypoint gets `slow_m × max(0, 1 − v_j /
//! slow_below_mps)` more: all of it planned still, none from `slow_below_mps` on.
//!
//! Both come on top of the clearance the layer already enforces. The speeds are those of the
//! trajectory handed to the layer, fixed for the whole repair, so the repair stays the same monotone
//! projection.
use crate::Vec3;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedClearance {
    /// Extra clearance per m/s above `above_mps` (s).
    pub per_speed_s: f32,
    /// Speeds up to this get none (m/s).
    pub above_mps: f32,
    /// The most extra clearance for speed (m).
    pub max_m: f32,
    /// Extra clearance of a waypoint planned still (m), fading to 0 at `slow_below_mps`.
    pub slow_m: f32,
    /// Speed from which a waypoint gets no slow clearance (m/s).
    pub slow_below_mps: f32,
    /// The trajectory's waypoint spacing (s).
    pub dt: f32,
}

impl SpeedClearance {
    /// Extra clearance (m) of each waypoint of `traj`, reached from `start` (the anchor) for the first.
    pub fn extra(&self, traj: &[Vec3], start: Vec3) -> Vec<f32> {
        let mut prev = start;
        traj.iter()
            .map(|q| {
                let v = (q - prev).norm() / self.dt;
                prev = *q;
                let fast = (self.per_speed_s * (v - self.above_mps)).clamp(0.0, self.max_m);
                let slow = if self.slow_below_mps > 0.0 { self.slow_m * (1.0 - v / self.slow_below_mps).max(0.0) } else { 0.0 };
                fast + slow
            })
            .collect()
    }

    /// Refuse values out of range: `Err((field, why))` (field names as in a `[shaping]` table).
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        crate::error::non_negative(&[("clearance_per_speed_s", self.per_speed_s), ("clearance_above_speed_mps", self.above_mps), ("clearance_speed_max_m", self.max_m), ("clearance_slow_m", self.slow_m), ("clearance_slow_below_mps", self.slow_below_mps)])?;
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(("dt", format!("must be a finite number > 0, got {}", self.dt)));
        }
        Ok(())
    }
}

/// Per-waypoint extra clearance, or none: `extra(None, ..)` is all zeros.
pub fn extra(speed: Option<&SpeedClearance>, traj: &[Vec3], start: Vec3) -> Vec<f32> {
    match speed {
        Some(s) => s.extra(traj, start),
        None => vec![0.0; traj.len()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grows_with_speed_above_the_threshold_and_stops_at_the_cap() {
        let s = SpeedClearance { per_speed_s: 0.1, above_mps: 1.5, max_m: 0.3, slow_m: 0.0, slow_below_mps: 1.0, dt: 0.2 };
        // Steps of 0.2, 0.6, 1.0 and 2.0 m in 0.2 s: 1, 3, 5 and 10 m/s.
        let traj = [Vec3::new(0.2, 0.0, 0.0), Vec3::new(0.8, 0.0, 0.0), Vec3::new(1.8, 0.0, 0.0), Vec3::new(3.8, 0.0, 0.0)];
        let e = s.extra(&traj, Vec3::zeros());
        let want = [0.0, 0.15, 0.3, 0.3];
        for (a, b) in e.iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{e:?}");
        }
        assert_eq!(extra(None, &traj, Vec3::zeros()), vec![0.0; 4]);
    }

    #[test]
    fn a_still_waypoint_gets_the_slow_clearance_fading_to_none_at_the_threshold() {
        let s = SpeedClearance { per_speed_s: 0.0, above_mps: 1.5, max_m: 0.3, slow_m: 0.2, slow_below_mps: 1.0, dt: 0.2 };
        // Steps of 0, 0.1, 0.2 and 0.4 m in 0.2 s: 0, 0.5, 1 and 2 m/s.
        let traj = [Vec3::zeros(), Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.3, 0.0, 0.0), Vec3::new(0.7, 0.0, 0.0)];
        let e = s.extra(&traj, Vec3::zeros());
        let want = [0.2, 0.1, 0.0, 0.0];
        for (a, b) in e.iter().zip(want) {
            assert!((a - b).abs() < 1e-5, "{e:?}");
        }
        // Both parts add: a fast waypoint with a low slow threshold gets only the speed part.
        let both = SpeedClearance { per_speed_s: 0.1, ..s };
        assert!((both.extra(&[Vec3::new(1.0, 0.0, 0.0)], Vec3::zeros())[0] - 0.3).abs() < 1e-5);
        assert!((both.extra(&[Vec3::zeros()], Vec3::zeros())[0] - 0.2).abs() < 1e-5);
    }

    #[test]
    fn refuses_negative_or_non_finite_values() {
        let ok = SpeedClearance { per_speed_s: 0.1, above_mps: 1.5, max_m: 0.3, slow_m: 0.0, slow_below_mps: 1.0, dt: 0.2 };
        assert!(ok.validate().is_ok());
        assert_eq!(SpeedClearance { per_speed_s: -0.1, ..ok }.validate().unwrap_err().0, "clearance_per_speed_s");
        assert_eq!(SpeedClearance { max_m: f32::NAN, ..ok }.validate().unwrap_err().0, "clearance_speed_max_m");
        assert_eq!(SpeedClearance { dt: 0.0, ..ok }.validate().unwrap_err().0, "dt");
        assert_eq!(SpeedClearance { slow_m: -0.1, ..ok }.validate().unwrap_err().0, "clearance_slow_m");
    }
}
