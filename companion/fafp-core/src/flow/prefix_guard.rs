//! Executable-prefix guard: the last check between a repaired trajectory and the vehicle.
//!
//! RSEPSS moves waypoints a few times per sampling step. When the network's candidate leaps 1.3 m or
//! more between two waypoints, the repaired waypoints can sit on both sides of a thin wall, or of a
//! wall end, each 0.4–0.5 m clear, with the chord between them through it; no outward move of the
//! points undoes a crossing (docs/BENCHMARKS.md, "Session 7"). The guard walks the prefix's
//! segments from the UAV position and, at the first one whose chord comes closer to the obstacle
//! model than `d_guard` (or than the segment's own start, when the UAV already is closer), stops the
//! prefix at the last sample before the violation: every later prefix waypoint holds that point.
//! Points beyond the prefix are untouched, and the next replan starts from the held point. Our
//! extension to the paper; a pure function of the trajectory and the model.
use super::clearance::Clearance;
use crate::Vec3;

/// Sample spacing along a segment (m).
pub const GUARD_STEP: f32 = 0.1;

/// What the guard did: the index of the first prefix segment it stopped, if any.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardReport {
    pub stopped_at: Option<usize>,
}

/// Guard the first `k` segments of `traj` (segment j runs from waypoint j−1, or `anchor` for j = 0,
/// to waypoint j).
pub fn guard_prefix(traj: &[Vec3], model: &dyn Clearance, anchor: Vec3, k: usize, d_guard: f32) -> (Vec<Vec3>, GuardReport) {
    let mut out = traj.to_vec();
    let k = k.min(out.len());
    let clearance = |q: &Vec3| model.nearest(q).map_or(f32::INFINITY, |(d, _)| d);
    for j in 0..k {
        let a = if j == 0 { anchor } else { out[j - 1] };
        let b = out[j];
        // Leaving a tight spot is allowed; coming closer than the bound, or than the start, is not.
        let bound = d_guard.min(clearance(&a)) - 1e-4;
        let n = ((b - a).norm() / GUARD_STEP).ceil().max(1.0) as usize;
        if let Some(i) = (1..=n).find(|&i| clearance(&(a + (b - a) * (i as f32 / n as f32))) < bound) {
            out[j..k].fill(a + (b - a) * ((i - 1) as f32 / n as f32));
            return (out, GuardReport { stopped_at: Some(j) });
        }
    }
    (out, GuardReport::default())
}

#[cfg(test)]
mod tests {
    use super::super::clearance::Cylinders;
    use super::*;
    use crate::planners::cylinder_fit::Cylinder;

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
        let (r, rep) = guard_prefix(&t, &trunk(), Vec3::zeros(), 8, 0.3);
        assert_eq!(rep.stopped_at, None);
        assert_eq!(r, t);
    }

    #[test]
    fn a_chord_through_a_trunk_is_stopped_before_it_and_the_suffix_kept() {
        // Waypoints at x = 1.2 and 2.8 are clear of the trunk at x = 2; the chord between them is not.
        let t: Vec<Vec3> = [0.6f32, 1.2, 2.8, 3.4, 4.0, 4.6, 5.2, 5.8, 6.4, 7.0].iter().map(|&x| Vec3::new(x, 0.0, 0.0)).collect();
        let model = trunk();
        assert!(min_chord(&t, &model, 8) < 0.0);
        let (r, rep) = guard_prefix(&t, &model, Vec3::zeros(), 8, 0.3);
        assert_eq!(rep.stopped_at, Some(2));
        assert!(min_chord(&r, &model, 8) >= 0.3 - 1e-3, "guarded chord clearance {}", min_chord(&r, &model, 8));
        assert_eq!(&r[..2], &t[..2]);
        assert!(r[2..8].iter().all(|q| *q == r[2]));
        assert_eq!(&r[8..], &t[8..]);
    }

    /// Property test over random trunk scenes: after the guard, no prefix chord comes closer to the
    /// model than min(d_guard, its start's clearance) (checked 5× denser than the guard samples, so
    /// within 0.02 m), waypoints up to the stop are untouched and the suffix is never changed.
    #[test]
    fn guarded_chords_keep_the_bound_on_random_scenes() {
        use crate::rng::Rng;
        let mut rng = Rng::new(5);
        let mut stopped = 0;
        for _ in 0..300 {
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
            let (r, rep) = guard_prefix(&t, &model, anchor, 8, 0.3);
            let stop = rep.stopped_at.unwrap_or(8);
            stopped += usize::from(rep.stopped_at.is_some());
            assert_eq!(&r[..stop], &t[..stop]);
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
        assert!(stopped > 30, "the scenes should exercise the guard ({stopped} stops)");
    }

    #[test]
    fn a_uav_already_close_may_move_away_but_not_closer() {
        let model = trunk();
        // Start 0.2 m from the trunk's surface (x = 1.5); moving away is allowed, moving in is not.
        let away: Vec<Vec3> = (1..=8).map(|i| Vec3::new(1.5 - 0.3 * i as f32, 0.0, 0.0)).collect();
        let (_, rep) = guard_prefix(&away, &model, Vec3::new(1.5, 0.0, 0.0), 8, 0.3);
        assert_eq!(rep.stopped_at, None);
        let into: Vec<Vec3> = (1..=8).map(|i| Vec3::new(1.5 + 0.1 * i as f32, 0.0, 0.0)).collect();
        let (r, rep) = guard_prefix(&into, &model, Vec3::new(1.5, 0.0, 0.0), 8, 0.3);
        assert_eq!(rep.stopped_at, Some(0));
        assert!(r[..8].iter().all(|q| (q - Vec3::new(1.5, 0.0, 0.0)).norm() < 1e-6));
    }
}
