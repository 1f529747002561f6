//! Choosing among a replan's candidate trajectories (`SamplerConfig::candidates` > 1).
//!
//! Every candidate is a complete sample of the same conditioned network from its own initial noise,
//! with the method's safety layer in the loop, so each is already repaired. They differ in where they
//! go round obstacles and how fast they close on the target; the score keeps the one that follows
//! best at the least remaining risk. It is Future-MPC's objective without the control terms (the
//! candidates are not integrated from accelerations), so the two planners weigh the same things:
//!
//! J = Σ_i e^{−i/24}·[‖p_i − g_i‖_xy − 0.3]_+²
//!   + Σ_i ω_i ( 60·[d_safe − d(p_i)]_+² + 400·1{d(p_i) < r_hit} ),   ω_i = 1 + 4 e^{−i/8},
//!
//! with g the target's path delayed by the follow distance (the most confident hypothesis, as
//! Future-MPC), d the clearance the repair measured against (seen space included) for the executable
//! prefix and the obstacle geometry alone beyond it (the rest is replanned before it is flown, and
//! seen space ends a few metres ahead), d_safe the repair's and r_hit the UAV radius plus 0.05 m.
use crate::follow_prior::lagged_reference;
use crate::planners::FOLLOW_DISTANCE;
use crate::safety::clearance::Clearance;
use fafp_types::planner::PlannerInput;
use fafp_types::Vec3;

/// Tolerance (m) of the tracking term: closer than this to the reference costs nothing.
pub const TRACK_TOLERANCE: f32 = 0.3;
/// Time constant (steps) of the tracking weight: the predicted future grows less certain with time.
pub const TRACK_DECAY_STEPS: f32 = 24.0;
/// Weight of the hinge clearance risk, and the flat cost of a point closer than `r_hit`.
pub const RISK_WEIGHT: f32 = 60.0;
pub const HIT_COST: f32 = 400.0;
/// r_hit = UAV radius + this (m).
pub const HIT_MARGIN: f32 = 0.05;

/// Tracking cost of waypoint `i` at `p` against reference point `g`.
pub fn tracking_term(i: usize, p: &Vec3, g: &Vec3) -> f32 {
    let w = (-(i as f32) / TRACK_DECAY_STEPS).exp();
    w * ((p.xy() - g.xy()).norm() - TRACK_TOLERANCE).max(0.0).powi(2)
}

/// Risk weight of waypoint `i`: the executed steps matter most.
pub fn risk_weight(i: usize) -> f32 {
    1.0 + 4.0 * (-(i as f32) / 8.0).exp()
}

/// Adds the clearance cost of waypoint `i` at signed distance `d` to `j` (Future-MPC adds one per
/// fitted cylinder; the two additions keep its float order).
pub fn add_risk(j: &mut f32, i: usize, d: f32, d_safe: f32, r_hit: f32) {
    if d < d_safe {
        let w = risk_weight(i);
        *j += w * RISK_WEIGHT * (d_safe - d).powi(2);
        if d < r_hit {
            *j += w * HIT_COST;
        }
    }
}

/// What a candidate is scored against, built once per replan.
pub struct Scorer<'a> {
    reference: Vec<Vec3>,
    prefix: &'a dyn Clearance,
    beyond: &'a dyn Clearance,
    k_prefix: usize,
    d_safe: f32,
    r_hit: f32,
}

impl<'a> Scorer<'a> {
    pub fn new(input: &PlannerInput, prefix: &'a dyn Clearance, beyond: &'a dyn Clearance, k_prefix: usize, d_safe: f32, r_hit: f32) -> Self {
        Scorer { reference: lagged_reference(input, FOLLOW_DISTANCE), prefix, beyond, k_prefix, d_safe, r_hit }
    }

    /// J of one candidate (lower is better); non-finite waypoints score +∞.
    pub fn cost(&self, traj: &[Vec3]) -> f32 {
        let mut j = 0.0f32;
        for (i, p) in traj.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) {
                return f32::INFINITY;
            }
            if let Some(g) = self.reference.get(i).or(self.reference.last()) {
                j += tracking_term(i, p, g);
            }
            let model = if i < self.k_prefix { self.prefix } else { self.beyond };
            if let Some((d, _)) = model.nearest(p) {
                add_risk(&mut j, i, d, self.d_safe, self.r_hit);
            }
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::clearance::Points;

    #[test]
    fn risk_is_zero_outside_d_safe_and_dominates_a_hit() {
        let risk = |i, d| {
            let mut j = 0.0;
            add_risk(&mut j, i, d, 0.6, 0.3);
            j
        };
        assert_eq!(risk(0, 0.7), 0.0);
        assert!(risk(0, 0.2) > HIT_COST);
        assert!(risk(0, 0.5) < risk(30, 0.2));
    }

    #[test]
    fn a_candidate_nearer_the_reference_and_clear_scores_lower() {
        let obs = [Vec3::new(3.0, 0.0, 0.0)];
        let pts = Points(&obs);
        let reference: Vec<Vec3> = (1..=10).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        let s = Scorer { reference: reference.clone(), prefix: &pts, beyond: &pts, k_prefix: 4, d_safe: 0.6, r_hit: 0.3 };
        let through: Vec<Vec3> = reference.clone();
        let round: Vec<Vec3> = reference.iter().map(|p| p + Vec3::new(0.0, 1.0, 0.0)).collect();
        let far: Vec<Vec3> = reference.iter().map(|p| p + Vec3::new(0.0, 4.0, 0.0)).collect();
        assert!(s.cost(&round) < s.cost(&through), "passing the obstacle beats hitting it");
        assert!(s.cost(&round) < s.cost(&far), "staying near the reference beats straying");
        let mut bad = round.clone();
        bad[5].x = f32::NAN;
        assert_eq!(s.cost(&bad), f32::INFINITY);
    }
}
