//! Executable-prefix guard: the last check between a repaired trajectory and the vehicle.
//!
//! RSEPSS moves waypoints a few times per sampling step. When the network's candidate leaps 1.3 m or
//! more between two waypoints, the repaired waypoints can sit on both sides of a thin wall, or of a
//! wall end, each 0.4–0.5 m clear, with the chord between them through it; no outward move of the
//! points undoes a crossing (docs/results/benchmarks_history.md, "Benchmark v1: the executable-prefix guard, and the paper suite with it"). The guard walks the prefix's
//! segments from the UAV position and checks each chord against the obstacle model: no sample may
//! come closer than `d_guard` (or than the segment's own start, when the UAV already is closer).
//! At the first chord that does:
//! - with `turn`, the segment is turned about its start in the horizontal plane, by the smallest of
//!   ±20°, ±40°, ±60°, ±80° (away from the obstacle first) whose chord keeps the bound, and every
//!   later prefix waypoint shifts with its end point, so the prefix keeps its shape and goes round;
//! - otherwise, or when no turn keeps the bound, the prefix stops at the last sample before the
//!   violation: every later prefix waypoint holds that point (`ours-hold`, on the final trajectory only: in a gap
//!   the model barely opens, the UAV held for 6 s while the network kept aiming at it,
//!   docs/results/benchmarks_history.md).
//! Points beyond the prefix are untouched, and the next replan starts from wherever the prefix
//! ends. Our extension to the paper; a pure function of the trajectory and the model.
use crate::safety::clearance::{chord_samples, Clearance};
use fafp_types::Vec3;

/// Sample spacing along a segment (m).
pub const GUARD_STEP: f32 = 0.1;

/// Headings tried for a stopped segment, in order (degrees; each also mirrored).
pub const TURN_DEGREES: [f32; 4] = [20.0, 40.0, 60.0, 80.0];

/// What the guard did: the first prefix segment it stopped (if any) and how many it turned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardReport {
    pub stopped_at: Option<usize>,
    pub turned: usize,
}

fn rotate_z(v: Vec3, deg: f32) -> Vec3 {
    let (s, c) = deg.to_radians().sin_cos();
    Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

/// Guard the first `k` segments of `traj` (segment j runs from waypoint j−1, or `anchor` for j = 0,
/// to waypoint j); `turn` enables turning a stopped segment (see the module notes).
pub fn guard_prefix(traj: &[Vec3], model: &dyn Clearance, anchor: Vec3, k: usize, d_guard: f32, turn: bool) -> (Vec<Vec3>, GuardReport) {
    let mut out = traj.to_vec();
    let mut rep = GuardReport::default();
    let k = k.min(out.len());
    let nearest = |q: &Vec3| model.nearest(q);
    let clearance = |q: &Vec3| nearest(q).map_or(f32::INFINITY, |(d, _)| d);
    // The first sample of a → b below `bound`: (its index i, the sample count n, its outward normal).
    let violation = |a: Vec3, b: Vec3, bound: f32| {
        chord_samples(a, b, GUARD_STEP).find_map(|(i, n, p)| nearest(&p).filter(|(d, _)| *d < bound).map(|(_, u)| (i, n, u)))
    };
    for j in 0..k {
        let a = if j == 0 { anchor } else { out[j - 1] };
        let b = out[j];
        // Leaving a tight spot is allowed; coming closer than the bound, or than the start, is not.
        let bound = d_guard.min(clearance(&a)) - 1e-4;
        let Some((i, n, u)) = violation(a, b, bound) else { continue };
        if turn {
            let v = b - a;
            // Turn away from the obstacle first: the sign whose heading gains on the outward normal.
            let away = if rotate_z(v, 1.0).dot(&u) >= rotate_z(v, -1.0).dot(&u) { 1.0 } else { -1.0 };
            let turned = TURN_DEGREES.iter().flat_map(|&t| [away * t, -away * t]).map(|t| a + rotate_z(v, t)).find(|c| violation(a, *c, bound).is_none());
            if let Some(c) = turned {
                let delta = c - b;
                out[j..k].iter_mut().for_each(|q| *q += delta);
                rep.turned += 1;
                continue;
            }
        }
        out[j..k].fill(a + (b - a) * ((i - 1) as f32 / n as f32));
        rep.stopped_at = Some(j);
        return (out, rep);
    }
    (out, rep)
}

#[cfg(test)]
mod tests {
    use crate::safety::clearance::Cylinders;
    use super::*;
    use crate::safety::cylinder_fit::Cylinder;

    fn trunk() -> Cylinders {
        Cylinders(vec![Cylinder { cx: 2.0, cy: 0.0, r: 0.3, z0: f32::NEG_INFINITY, z1: 10.0 }])
    }

    fn min_chord(traj: &[Vec3], model: &dyn Clearance, k: usize) -> f32 {
        let mut prev = Vec3::zeros();
        let mut m = f32::INFINITY;
        for q in &traj[..k] {
            for i in 0..=50 {
                m = m.min(model.nearest(&(prev + (q - prev) * (i as f32 / 50.0))).unwrap().0);
            }
            prev = *q;
        }
        m
    }

    #[test]
    fn clear_prefix_is_untouched() {
        let t: Vec<Vec3> = (1..=16).map(|i| Vec3::new(0.5 * i as f32, 2.0, 0.0)).collect();
        let (r, rep) = guard_prefix(&t, &trunk(), Vec3::zeros(), 8, 0.3, false);
        assert_eq!(rep.stopped_at, None);
        assert_eq!(r, t);
    }

    #[test]
    fn a_chord_through_a_trunk_is_stopped_before_it_and_the_suffix_kept() {
        // Waypoints at x = 1.2 and 2.8 are clear of the trunk at x = 2; the chord between them is not.
        let t: Vec<Vec3> = [0.6f32, 1.2, 2.8, 3.4, 4.0, 4.6, 5.2, 5.8, 6.4, 7.0].iter().map(|&x| Vec3::new(x, 0.0, 0.0)).collect();
        let model = trunk();
        assert!(min_chord(&t, &model, 8) < 0.0);
        let (r, rep) = guard_prefix(&t, &model, Vec3::zeros(), 8, 0.3, false);
        assert_eq!(rep.stopped_at, Some(2));
        assert!(min_chord(&r, &model, 8) >= 0.3 - 1e-3, "guarded chord clearance {}", min_chord(&r, &model, 8));
        assert_eq!(&r[..2], &t[..2]);
        assert!(r[2..8].iter().all(|q| *q == r[2]));
        assert_eq!(&r[8..], &t[8..]);
    }

    #[test]
    fn a_chord_through_a_lone_trunk_is_turned_round_it() {
        let t: Vec<Vec3> = [0.6f32, 1.2, 2.8, 3.4, 4.0, 4.6, 5.2, 5.8, 6.4, 7.0].iter().map(|&x| Vec3::new(x, 0.0, 0.0)).collect();
        let model = trunk();
        let (r, rep) = guard_prefix(&t, &model, Vec3::zeros(), 8, 0.3, true);
        assert_eq!(rep, GuardReport { stopped_at: None, turned: 1 });
        assert!(min_chord(&r, &model, 8) >= 0.3 - 1e-3, "turned chord clearance {}", min_chord(&r, &model, 8));
        assert_eq!(&r[..2], &t[..2]);
        // The turned segment keeps its length, and the rest of the prefix shifts with its end.
        assert!(((r[2] - r[1]).norm() - 1.6).abs() < 1e-4);
        let delta = r[2] - t[2];
        assert!(delta.y.abs() > 0.3, "the end point moves sideways: {delta:?}");
        assert!((2..8).all(|j| (r[j] - t[j] - delta).norm() < 1e-5));
        assert_eq!(&r[8..], &t[8..]);
    }

    #[test]
    fn a_chord_into_a_wall_with_no_way_round_still_holds() {
        // A wall of touching trunks across the path, its face at x ≈ 1.2, the UAV 0.32 m from it:
        // every heading within ±80° of straight at it comes closer than 0.3 m.
        let wall = Cylinders((0..41).map(|i| Cylinder { cx: 1.5, cy: -4.0 + 0.2 * i as f32, r: 0.3, z0: f32::NEG_INFINITY, z1: 10.0 }).collect());
        let anchor = Vec3::new(0.88, 0.0, 0.0);
        let t: Vec<Vec3> = (1..=10).map(|i| anchor + Vec3::new(0.6 * i as f32, 0.0, 0.0)).collect();
        let (r, rep) = guard_prefix(&t, &wall, anchor, 8, 0.3, true);
        assert_eq!(rep, GuardReport { stopped_at: Some(0), turned: 0 });
        assert!(r[..8].iter().all(|q| *q == r[0] && q.x < 0.9));
        assert_eq!(&r[8..], &t[8..]);
    }

    /// Property test over random trunk scenes: after the guard, no prefix chord comes closer to the
    /// model than min(d_guard, its start's clearance) (checked 5× denser than the guard samples, so
    /// within 0.02 m), with or without turns; holding leaves the waypoints up to the stop untouched;
    /// the suffix is never changed.
    #[test]
    fn guarded_chords_keep_the_bound_on_random_scenes() {
        use fafp_types::rng::Rng;
        let mut rng = Rng::new(5);
        let (mut stopped, mut turned) = (0, 0);
        for case in 0..600 {
            let turn = case % 2 == 1;
            let model = Cylinders(
                (0..5)
                    .map(|_| Cylinder { cx: rng.uniform_f32(0.5, 8.0), cy: rng.uniform_f32(-2.0, 2.0), r: rng.uniform_f32(0.15, 0.5), z0: f32::NEG_INFINITY, z1: 10.0 })
                    .collect(),
            );
            let anchor = Vec3::zeros();
            if model.nearest(&anchor).unwrap().0 < 0.3 {
                continue;
            }
            let step = rng.uniform_f32(0.3, 1.8);
            let t: Vec<Vec3> = (1..=16).map(|i| Vec3::new(step * i as f32, 0.4 * rng.normal() as f32, 0.0)).collect();
            let (r, rep) = guard_prefix(&t, &model, anchor, 8, 0.3, turn);
            let stop = rep.stopped_at.unwrap_or(8);
            stopped += usize::from(rep.stopped_at.is_some());
            turned += rep.turned;
            if !turn {
                assert_eq!(&r[..stop], &t[..stop]);
            }
            assert_eq!(&r[8..], &t[8..]);
            let mut prev = anchor;
            for q in &r[..8] {
                let bound = 0.3f32.min(model.nearest(&prev).unwrap().0);
                for i in 0..=100 {
                    let d = model.nearest(&(prev + (q - prev) * (i as f32 / 100.0))).unwrap().0;
                    assert!(d >= bound - 0.02, "chord at {d} below {bound}");
                }
                prev = *q;
            }
        }
        assert!(stopped > 30 && turned > 30, "the scenes should exercise the guard ({stopped} stops, {turned} turns)");
    }

    #[test]
    fn a_uav_already_close_may_move_away_but_not_closer() {
        let model = trunk();
        // Start 0.2 m from the trunk's surface (x = 1.5); moving away is allowed, moving in is not.
        let away: Vec<Vec3> = (1..=8).map(|i| Vec3::new(1.5 - 0.3 * i as f32, 0.0, 0.0)).collect();
        let (_, rep) = guard_prefix(&away, &model, Vec3::new(1.5, 0.0, 0.0), 8, 0.3, false);
        assert_eq!(rep.stopped_at, None);
        let into: Vec<Vec3> = (1..=8).map(|i| Vec3::new(1.5 + 0.1 * i as f32, 0.0, 0.0)).collect();
        let (r, rep) = guard_prefix(&into, &model, Vec3::new(1.5, 0.0, 0.0), 8, 0.3, false);
        assert_eq!(rep.stopped_at, Some(0));
        assert!(r[..8].iter().all(|q| (q - Vec3::new(1.5, 0.0, 0.0)).norm() < 1e-6));
    }
}
