//! Why an executed benchmark step touched an obstacle (`companion bench --contacts`).
//!
//! For each collided step we take the point of the executed segment closest to the true geometry
//! and compare three things there:
//! - the true clearance,
//! - the clearance the safety mechanism measured against (the obstacle model fitted to that replan's
//!   samples),
//! - the distance to the nearest sample the planner received.
//!
//! Causes:
//! - `fallback`: that replan's plan was rejected and the previous plan's tail was executed.
//! - `unseen`: no sample within `SEEN_M` of the contact point. The crop (R_obs, M) never showed
//!   that surface, so no model could.
//! - `model`: samples are there, but the model put the point ≥ d_safe − `SLACK_M` away, so the
//!   fitted geometry under-covers the surface.
//! - `repair`: the model itself saw the point inside d_safe − `SLACK_M`. The sampler's repair did
//!   not clear it.
use fafp_plan::safety::clearance::{build, Geometry};
use crate::geometry::ObstacleField;
use crate::rollout::EpisodeResult;
use fafp_types::Vec3;

/// A sample this close to the contact point counts as having seen that surface (m).
pub const SEEN_M: f32 = 0.5;
/// Model clearance within this of d_safe counts as repaired (m).
pub const SLACK_M: f32 = 0.05;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cause {
    Fallback,
    Unseen,
    Model,
    Repair,
}

impl Cause {
    pub fn as_str(&self) -> &'static str {
        match self {
            Cause::Fallback => "fallback",
            Cause::Unseen => "unseen",
            Cause::Model => "model",
            Cause::Repair => "repair",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Contact {
    /// Executed step index (into `EpisodeResult::states`) and its replan.
    pub step: usize,
    pub replan: usize,
    pub point: Vec3,
    /// Centre-to-surface distance of the true geometry there (m; < UAV radius = contact).
    pub true_clearance: f32,
    /// The obstacle model's signed clearance there (m).
    pub model_clearance: f32,
    /// The model's clearance at the step's waypoint (the point the repair acts on) and the
    /// step's length (m): a clear waypoint with a touching segment is a cut corner.
    pub waypoint_model_clearance: f32,
    pub step_length: f32,
    /// Distance to the nearest obstacle sample of that replan (m).
    pub nearest_sample: f32,
    pub cause: Cause,
}

/// Diagnose every collided step of `res`, which must have been run with `record_plans`.
/// `d_safe` is the clearance the method's safety mechanism enforces on the model.
pub fn diagnose(res: &EpisodeResult, field: &ObstacleField, k_exec: usize, check_step: f32, geometry: Geometry, d_safe: f32) -> Vec<Contact> {
    let mut out = vec![];
    for (i, _) in res.collisions.iter().enumerate().filter(|(_, c)| **c) {
        let replan = i / k_exec.max(1);
        let Some(samples) = res.observed_obstacles.get(replan) else { continue };
        let a = if i == 0 { res.start } else { res.states[i - 1] };
        let b = res.states[i];
        let n = (((b - a).norm() / check_step).ceil() as usize).max(1);
        let (point, true_clearance) = (0..=n)
            .map(|k| {
                let p = a + (b - a) * (k as f32 / n as f32);
                (p, field.distance(&p, 5.0))
            })
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap_or((b, 0.0));
        // World frame: vertical z as in the ego frame, ground at z = 0.
        let model = build(samples, 0.0, geometry);
        let model_clearance = model.nearest(&point).map_or(f32::INFINITY, |(d, _)| d);
        let waypoint_model_clearance = model.nearest(&b).map_or(f32::INFINITY, |(d, _)| d);
        let step_length = (b - a).norm();
        let nearest_sample = samples.iter().map(|s| (s - point).norm()).fold(f32::INFINITY, f32::min);
        // The surface point nearest the contact lies about `true_clearance` from it.
        let cause = if res.failed_replans.contains(&replan) {
            Cause::Fallback
        } else if nearest_sample > true_clearance + SEEN_M {
            Cause::Unseen
        } else if model_clearance >= d_safe - SLACK_M {
            Cause::Model
        } else {
            Cause::Repair
        };
        out.push(Contact { step: i, replan, point, true_clearance, model_clearance, waypoint_model_clearance, step_length, nearest_sample, cause });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Obstacle;

    fn ring(cx: f32, cy: f32, r: f32) -> Vec<Vec3> {
        (0..16).flat_map(|a| {
            let th = a as f32 * std::f32::consts::PI / 8.0;
            [1.0f32, 2.5, 4.0].map(|z| Vec3::new(cx + r * th.cos(), cy + r * th.sin(), z))
        })
        .collect()
    }

    #[test]
    fn causes_are_told_apart() {
        let field = ObstacleField::new(&[Obstacle::Cylinder { center: [2.0, 0.0], radius: 0.3, z_min: 0.0, z_max: 6.0 }]);
        // Four steps along y = 0.1 through the trunk; the second one is inside it.
        let states: Vec<Vec3> = (1..=4).map(|i| Vec3::new(i as f32, 0.1, 2.5)).collect();
        let collisions: Vec<bool> = states.iter().map(|q| field.distance(q, 5.0) < 0.25).collect();
        assert_eq!(collisions, vec![false, true, false, false]);
        let mut res = EpisodeResult { start: Vec3::new(0.0, 0.1, 2.5), states, collisions, ..Default::default() };
        res.observed_obstacles = vec![ring(2.0, 0.0, 0.3)];
        let c = diagnose(&res, &field, 4, 0.1, Geometry::Cylinders, 0.6);
        assert_eq!(c.len(), 1);
        assert_eq!((c[0].step, c[0].replan, c[0].cause), (1, 0, Cause::Repair));
        assert!(c[0].model_clearance < 0.0 && c[0].true_clearance == 0.0);
        // The samples show another trunk only: the contact surface was never seen.
        res.observed_obstacles = vec![ring(2.0, 3.0, 0.3)];
        assert_eq!(diagnose(&res, &field, 4, 0.1, Geometry::Cylinders, 0.6)[0].cause, Cause::Unseen);
        res.failed_replans = vec![0];
        assert_eq!(diagnose(&res, &field, 4, 0.1, Geometry::Cylinders, 0.6)[0].cause, Cause::Fallback);
        // A graze (clearance 0.2 m) past the trunk, which one sample on its flank shows: the raw
        // samples put the path 0.58 m away, so the model, not the repair, is wrong.
        let states: Vec<Vec3> = (1..=4).map(|i| Vec3::new(i as f32, 0.5, 2.5)).collect();
        let collisions = states.iter().map(|q| field.distance(q, 5.0) < 0.25).collect();
        let res = EpisodeResult { start: Vec3::new(0.0, 0.5, 2.5), states, collisions, observed_obstacles: vec![vec![Vec3::new(2.3, 0.0, 2.5)]], ..Default::default() };
        let m = diagnose(&res, &field, 4, 0.1, Geometry::Points, 0.6);
        assert_eq!(m[0].cause, Cause::Model, "{m:?}");
    }
}
