//! How a plan is flown, one definition for the streamer and the benchmark's tracked execution: how a
//! stream samples a plan ([`sample_waypoints`]) and where a replan starts ([`start_state`]).
use fafp_types::vehicle::UavState;
use fafp_types::Vec3;

/// The plan `points` (waypoints every `dt`, the start first, at least two) at `s` steps after its
/// start (clamped to [0, last]): position piecewise linear; velocity interpolated between segment
/// mid-points, so acceleration (its derivative) is piecewise constant and bounded by the plan's own
/// second differences.
pub fn sample_waypoints(points: &[Vec3], dt: f32, s: f64) -> (Vec3, Vec3, Vec3) {
    let n = points.len();
    debug_assert!(n >= 2);
    let s = s.clamp(0.0, (n - 1) as f64);
    let i = (s.floor() as usize).min(n - 2);
    let f = (s - i as f64).clamp(0.0, 1.0) as f32;
    let position = points[i] + (points[i + 1] - points[i]) * f;
    let seg_v = |j: usize| (points[j + 1] - points[j]) / dt;
    // Segment j's velocity sits at time j + 0.5.
    let m = s - 0.5;
    let (velocity, acceleration) = if m <= 0.0 || n == 2 {
        (seg_v(0), Vec3::zeros())
    } else {
        let j = (m.floor() as usize).min(n - 2);
        if j + 1 > n - 2 {
            (seg_v(n - 2), Vec3::zeros())
        } else {
            let g = (m - j as f64).clamp(0.0, 1.0) as f32;
            let (a, b) = (seg_v(j), seg_v(j + 1));
            (a + (b - a) * g, (b - a) / dt)
        }
    };
    (position, velocity, acceleration)
}

/// The state a replan starts from: the current plan's state when the vehicle is within `within`
/// metres of it (plans then join without a jump, and tracking error does not feed back into the
/// plan), else the measured state.
pub fn start_state(measured: UavState, planned: Option<UavState>, within: f32) -> UavState {
    match planned {
        Some(p) if within > 0.0 && (p.position - measured.position).norm() <= within => p,
        _ => measured,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(v: f32, n: usize) -> Vec<Vec3> {
        (0..n).map(|k| Vec3::new(v * 0.2 * k as f32, 0.0, 2.5)).collect()
    }

    #[test]
    fn sampling_a_plan() {
        let p = line(2.0, 20);
        let (pos, vel, acc) = sample_waypoints(&p, 0.2, 2.5);
        assert!((pos.x - 1.0).abs() < 1e-5 && (vel.x - 2.0).abs() < 1e-4 && acc.norm() < 1e-3);
        let (pos, _, _) = sample_waypoints(&p, 0.2, 99.0);
        assert_eq!(pos, p[19], "held at the end");
    }

    #[test]
    fn start_state_joins_the_plan_only_when_close() {
        let at = |x: f32| UavState { position: Vec3::new(x, 0.0, 2.5), velocity: Vec3::zeros(), acceleration: Vec3::zeros() };
        assert_eq!(start_state(at(0.0), Some(at(0.5)), 1.0), at(0.5));
        assert_eq!(start_state(at(0.0), Some(at(1.5)), 1.0), at(0.0), "too far: the measured state");
        assert_eq!(start_state(at(0.0), None, 1.0), at(0.0));
        assert_eq!(start_state(at(0.0), Some(at(0.5)), 0.0), at(0.0), "0 disables it");
    }
}
