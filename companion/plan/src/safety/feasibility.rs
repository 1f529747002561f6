//! The check a plan passes before it is flown: its executable prefix must be flyable. `companion run`
//! rejects a plan that fails it (a planner failure: the last valid plan is kept while it stays clear),
//! and `companion bench --as-flown` does the same, so the benchmark loses the replans a flight loses
//! instead of executing a jump exactly.
use fafp_types::error::{CoreError, Result};
use fafp_types::Vec3;

/// A plan whose first `FEASIBLE_PREFIX_STEPS`·K_exec steps (what the vehicle may fly before the
/// next replan, and the one after if that fails) include a step longer than
/// `FEASIBLE_SPEED_FACTOR`·max_speed·Δt is infeasible: the safety repair can move a waypoint metres
/// away from where the vehicle is (seen in flight: 5 m in one 0.2 s step beside a tree), and
/// streaming that makes PX4 fly a long way off the checked path to reach it.
pub const FEASIBLE_PREFIX_STEPS: usize = 2;
pub const FEASIBLE_SPEED_FACTOR: f32 = 1.5;

/// The longest flyable step (m) of `dt` at `max_speed`: `FEASIBLE_SPEED_FACTOR`·max_speed·Δt.
pub fn max_step(max_speed: f32, dt: f32) -> f32 {
    FEASIBLE_SPEED_FACTOR * max_speed * dt
}

/// The first of the first `steps` steps of `points` (start first) longer than `max_step`, with its
/// length (pure).
pub fn infeasible_step(points: &[Vec3], steps: usize, max_step: f32) -> Option<(usize, f32)> {
    points.windows(2).take(steps).enumerate().map(|(j, w)| (j, (w[1] - w[0]).norm())).find(|&(_, l)| l > max_step)
}

/// `Err(InvalidPlan)` naming the step when `points` (the start, then the plan's waypoints every
/// `dt`) has an infeasible step in its executable prefix of `k_exec` steps per replan.
pub fn check_prefix(points: &[Vec3], max_speed: f32, dt: f32, k_exec: usize) -> Result<()> {
    let max_step = max_step(max_speed, dt);
    match infeasible_step(points, FEASIBLE_PREFIX_STEPS * k_exec, max_step) {
        Some((j, len)) => Err(CoreError::InvalidPlan(format!("step {j} of the plan is {len:.2} m in {dt} s (at most {max_step:.2} m)"))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_that_jumps_is_infeasible() {
        let line: Vec<Vec3> = (0..10).map(|i| Vec3::new(0.5 * i as f32, 0.0, 2.5)).collect();
        assert_eq!(infeasible_step(&line, 8, 0.6), None);
        let mut jump = line.clone();
        jump[1] = Vec3::new(-4.0, -3.0, 2.5);
        let (j, l) = infeasible_step(&jump, 8, 0.6).unwrap();
        assert_eq!(j, 0);
        assert!((l - 5.0).abs() < 1e-4);
        // 2 m/s max speed, 0.2 s, 4 steps per replan: at most 0.6 m per step over 8 steps.
        let e = check_prefix(&jump, 2.0, 0.2, 4).unwrap_err().to_string();
        assert!(e.contains("step 0 of the plan is 5.00 m") && e.contains("at most 0.60 m"), "{e}");
        assert!(check_prefix(&line, 2.0, 0.2, 4).is_ok());
        let mut late = line;
        late[9].x += 3.0;
        assert_eq!(infeasible_step(&late, 8, 0.6), None, "past the checked prefix");
    }
}
