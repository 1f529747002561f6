//! The obstacle-blind follow prior: where a follower would fly if there were no obstacles.
//!
//! Two pieces, shared by Future-MPC (its tracking reference) and the flow planners (the centre of
//! their trajectory normalisation, so the network learns only the expert's deviation from it):
//! - [`lagged_target_path`]: the target's own path (history ++ predicted future) delayed by the time
//!   it takes to cover the follow distance. Behind the target that path is clear (the target went
//!   there), and at a delay the follower neither cuts corners nor overtakes in turns.
//! - [`follow_prior`]: a double integrator starting from the UAV state that tracks that path with a
//!   critically damped PD law under the speed and acceleration limits — smooth, feasible, anchored.
use fafp_types::planner::PlannerInput;
use fafp_types::vehicle::Limits;
use fafp_types::Vec3;

/// The lagged path of the input's most confident target future (the target held where it is when
/// there is none): the reference the follow prior, Future-MPC and the candidate score track.
pub fn lagged_reference(input: &PlannerInput, follow: f32) -> Vec<Vec3> {
    let f = input.futures;
    let target = *input.target_history.last().unwrap_or(&Vec3::zeros());
    let future = f.hypotheses.get(f.best()).cloned().unwrap_or_else(|| vec![target; input.horizon]);
    lagged_target_path(input.target_history, &future, input.dt, follow)
}

/// `history` ends at the current target (t = 0); `future[i]` is at t = (i+1)·dt. Returns one point
/// per future step. The delay is `follow / v_target` with the target speed from its last two samples.
pub fn lagged_target_path(history: &[Vec3], future: &[Vec3], dt: f32, follow: f32) -> Vec<Vec3> {
    let n = history.len();
    if future.is_empty() {
        return vec![];
    }
    let speed = if n >= 2 { (history[n - 1] - history[n - 2]).xy().norm() / dt } else { 0.0 };
    let lag = follow / speed.max(0.5);
    let at = |t: f32| -> Vec3 {
        // Sample index on the joint timeline history ++ future, linear interpolation.
        let k = t / dt + (n as f32 - 1.0);
        let k0 = k.floor().max(0.0) as usize;
        let u = (k - k0 as f32).clamp(0.0, 1.0);
        let get = |j: usize| if j < n { history[j] } else { future[(j - n).min(future.len() - 1)] };
        get(k0) * (1.0 - u) + get(k0 + 1) * u
    };
    (0..future.len()).map(|i| at((i + 1) as f32 * dt - lag)).collect()
}

/// Natural frequency (rad/s) of the prior's tracking law; damping ratio 1.
pub const PRIOR_OMEGA: f32 = 1.2;

/// H waypoints (ego frame) of a double integrator from (`p0`, `v0`) tracking `path` (one point per
/// step, e.g. [`lagged_target_path`]) in the horizontal plane and `limits.altitude` vertically, with
/// |a| ≤ max_accel and |v| ≤ max_speed. Integrated at 4 substeps per `dt`.
pub fn follow_prior(p0: Vec3, v0: Vec3, path: &[Vec3], dt: f32, limits: &Limits) -> Vec<Vec3> {
    let (kp, kd) = (PRIOR_OMEGA * PRIOR_OMEGA, 2.0 * PRIOR_OMEGA);
    let sub = 4;
    let h = dt / sub as f32;
    let (mut p, mut v) = (p0, v0);
    let mut out = Vec::with_capacity(path.len());
    for (i, g) in path.iter().enumerate() {
        let goal = Vec3::new(g.x, g.y, limits.altitude);
        // Path velocity by finite differences (feed-forward), zero vertically.
        let next = path.get(i + 1).unwrap_or(g);
        let prev = if i == 0 { g } else { &path[i - 1] };
        let span = if i == 0 || i + 1 == path.len() { 1.0 } else { 2.0 };
        let mut gv = (next - prev) / (span * dt);
        gv.z = 0.0;
        for _ in 0..sub {
            let mut a = (goal - p) * kp + (gv - v) * kd;
            let an = a.norm();
            if an > limits.max_accel && an > 0.0 {
                a *= limits.max_accel / an;
            }
            v += a * h;
            let vn = v.norm();
            if vn > limits.max_speed && vn > 0.0 {
                v *= limits.max_speed / vn;
            }
            p += v * h;
        }
        out.push(p);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: Limits = Limits { max_speed: 4.0, max_accel: 5.0, z_min: -1.5, z_max: 3.5, altitude: 0.0 };

    #[test]
    fn lag_is_follow_distance_over_speed() {
        // Target at 2 m/s along +x; 2 m follow distance = 1 s delay = 5 steps at 0.2 s.
        let hist: Vec<Vec3> = (0..16).map(|i| Vec3::new(0.4 * i as f32, 0.0, 0.0)).collect();
        let fut: Vec<Vec3> = (1..=64).map(|i| Vec3::new(6.0 + 0.4 * i as f32, 0.0, 0.0)).collect();
        let path = lagged_target_path(&hist, &fut, 0.2, 2.0);
        assert_eq!(path.len(), 64);
        assert!((path[4].x - 6.0).abs() < 1e-4, "{}", path[4].x);
        assert!((path[63].x - (fut[63].x - 2.0)).abs() < 1e-3);
    }

    #[test]
    fn prior_is_anchored_feasible_and_converges() {
        let path: Vec<Vec3> = (1..=64).map(|i| Vec3::new(3.0 + 0.4 * i as f32, 2.0, 0.0)).collect();
        let v0 = Vec3::new(-1.0, 0.0, 0.3);
        let q = follow_prior(Vec3::zeros(), v0, &path, 0.2, &LIM);
        assert_eq!(q.len(), 64);
        // First waypoint within one step of the start, moving along v0 initially.
        assert!(q[0].norm() < 0.2 * 4.0);
        let mut prev_v = v0;
        let mut prev = Vec3::zeros();
        for p in &q {
            let v = (p - prev) / 0.2;
            assert!(v.norm() <= 4.0 + 1e-3, "speed {}", v.norm());
            assert!((v - prev_v).norm() / 0.2 <= 5.0 * 1.6, "accel");
            prev_v = v;
            prev = *p;
        }
        assert!((q[63] - path[63]).norm() < 1.0, "{:?} vs {:?}", q[63], path[63]);
    }
}
