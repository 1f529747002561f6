//! The trail guide: when an obstacle hides the target, follow its trail to where it was last in
//! sight (pure).
//!
//! The planners are local: they plan toward the target's current position and predicted future
//! within an 8 m obstacle crop. When the target has gone through a wall gap that the follower has
//! not reached, the straight line to the target runs through the wall, and the plan slides along
//! the wall face away from the gap or stalls there (measured in the emulator sweeps of
//! `fcitl_ood_combined_wall`: runs ending 20–60 m behind the target). The target's own recent
//! path shows the way round. So the planner is conditioned on the target *as it was* at the
//! newest trail sample the follower can see — the chord from the follower to it keeps
//! `clearance` from every perceived obstacle point — with the history and predicted future of
//! that moment. As the follower moves, newer samples come into sight and the guide catches up
//! with the target. Nothing changes while the target itself is in sight, or while it is within
//! `engage` of the follower: near the target the planner's own obstacle handling is what the
//! benchmark measures, and a guide that took over behind every tree would hold the follower a
//! trail's lag behind a target it could reach directly.
use fafp_types::Vec3;

/// Settings of the trail guide (part of a method's runtime inputs, not of the network).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrailGuide {
    /// How far back the trail is kept (samples at the rollout's Δt).
    pub samples: usize,
    /// A trail sample is in sight when the chord to it passes no perceived point closer than this (m).
    pub clearance: f32,
    /// The guide engages only when the target is farther than this (m, horizontal).
    pub engage: f32,
}

impl TrailGuide {
    /// The defaults: a 10 s trail, in sight at the UAV radius plus 0.25 m, engaged beyond `engage`
    /// (the runtime and the benchmark pass the mission's tracking tolerance, STT@8's 8 m: beyond
    /// it the follower has lost the target).
    pub fn new(dt: f32, uav_radius: f32, engage: f32) -> Self {
        TrailGuide { samples: (TRAIL_S / dt).round().max(1.0) as usize, clearance: uav_radius + SIGHT_MARGIN_M, engage }
    }

    /// Index of the trail sample the planner should treat as the target (see [`guide_index`]): the
    /// newest one unless the target is farther than `engage` and hidden.
    pub fn target_index(&self, trail: &[Vec3], from: &Vec3, points: &[Vec3]) -> usize {
        let newest = trail.len().saturating_sub(1);
        match trail.last() {
            Some(t) if (t - from).xy().norm() > self.engage => guide_index(trail, from, points, self.clearance),
            _ => newest,
        }
    }
}

/// How many target samples a caller keeps: `history` without a guide, at least the guide's trail
/// with one.
pub fn samples_kept(guide: Option<&TrailGuide>, history: usize) -> usize {
    guide.map_or(history, |g| g.samples.max(history))
}

/// Trail length (s) kept by [`TrailGuide::new`].
pub const TRAIL_S: f32 = 10.0;
/// Clearance beyond the UAV radius that a chord must keep to count as "in sight" (m).
pub const SIGHT_MARGIN_M: f32 = 0.25;

/// Distance from `q` to the segment a → b.
fn segment_distance(a: &Vec3, b: &Vec3, q: &Vec3) -> f32 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let s = if l2 > 1e-12 { ((q - a).dot(&ab) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (a + ab * s - q).norm()
}

/// Whether the chord `from` → `to` keeps `clearance` from every point.
pub fn in_sight(from: &Vec3, to: &Vec3, points: &[Vec3], clearance: f32) -> bool {
    points.iter().all(|q| segment_distance(from, to, q) >= clearance)
}

/// Index of the newest `trail` sample (oldest → newest) in sight from `from`; the newest sample
/// when none is (nothing to guide by: plan toward the target as without the guide).
pub fn guide_index(trail: &[Vec3], from: &Vec3, points: &[Vec3], clearance: f32) -> usize {
    let newest = trail.len().saturating_sub(1);
    (0..trail.len()).rev().find(|&j| in_sight(from, &trail[j], points, clearance)).unwrap_or(newest)
}

/// The `history` samples ending at trail index `end` (oldest first), the first sample repeated
/// before the trail starts — as the benchmark's history repeats a track's first sample.
pub fn history_ending_at(trail: &[Vec3], end: usize, history: usize) -> Vec<Vec3> {
    (0..history).map(|k| trail[(end + k + 1).saturating_sub(history).min(end)]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall along x = 5 from y = −10 to y = 2 (points every 0.2 m), a gap above y = 2.
    fn wall() -> Vec<Vec3> {
        (0..=60).map(|i| Vec3::new(5.0, -10.0 + 0.2 * i as f32, 2.5)).collect()
    }

    /// The target went east at y = 4 through the gap, then turned south behind the wall.
    fn trail() -> Vec<Vec3> {
        let mut t: Vec<Vec3> = (0..10).map(|i| Vec3::new(i as f32, 4.0, 2.5)).collect();
        t.extend((1..10).map(|i| Vec3::new(9.0, 4.0 - i as f32, 2.5)));
        t
    }

    #[test]
    fn a_target_in_sight_is_its_own_guide() {
        let t = trail();
        let from = Vec3::new(7.0, 0.0, 2.5);
        assert_eq!(guide_index(&t, &from, &wall(), 0.5), t.len() - 1);
    }

    #[test]
    fn behind_the_wall_the_guide_is_the_last_trail_sample_in_sight() {
        let t = trail();
        // West of the wall: the target (9, −5) is hidden; the newest sample in sight is on the
        // target's way through the gap, not behind the wall.
        let from = Vec3::new(2.0, -2.0, 2.5);
        let j = guide_index(&t, &from, &wall(), 0.5);
        assert!(j < t.len() - 1, "the target is hidden");
        let g = t[j];
        assert!(in_sight(&from, &g, &wall(), 0.5));
        assert!(g.y >= 2.5, "the guide is by the gap, not behind the wall: {g:?}");
        // Every newer sample is hidden.
        assert!(t[j + 1..].iter().all(|q| !in_sight(&from, q, &wall(), 0.5)));
    }

    #[test]
    fn the_guide_engages_only_beyond_its_distance() {
        let t = trail();
        let from = Vec3::new(2.0, -2.0, 2.5); // 7.6 m from the hidden target (9, −5)
        let near = TrailGuide { samples: t.len(), clearance: 0.5, engage: 8.0 };
        assert_eq!(near.target_index(&t, &from, &wall()), t.len() - 1);
        let far = TrailGuide { engage: 5.0, ..near };
        assert_eq!(far.target_index(&t, &from, &wall()), guide_index(&t, &from, &wall(), 0.5));
        assert!(far.target_index(&t, &from, &wall()) < t.len() - 1);
    }

    #[test]
    fn nothing_in_sight_keeps_the_target() {
        let t = trail();
        let from = Vec3::new(5.0, -3.0, 2.5); // inside the wall's clearance: every chord is blocked
        assert_eq!(guide_index(&t, &from, &wall(), 0.5), t.len() - 1);
    }

    #[test]
    fn history_ends_at_the_guide_and_repeats_the_first_sample() {
        let t = trail();
        assert_eq!(history_ending_at(&t, 4, 3), vec![t[2], t[3], t[4]]);
        assert_eq!(history_ending_at(&t, 1, 4), vec![t[0], t[0], t[0], t[1]]);
    }
}
