//! What a planner is given and what it returns: the [`Planner`] trait every method implements (ours,
//! the baselines, the unrepaired flow networks), with its input in the ego frame and the check every
//! plan passes before anything flies or scores it.
use crate::error::{CoreError, Result};
use crate::predictor::TargetFutures;
use crate::ego::EgoFrame;
use crate::vehicle::{Limits, UavState};
use crate::Vec3;

/// One obstacle scan's horizontal field of view: where the sensor was and which way it faced (in
/// the frame of the points it is used with), its half-angle and range. Space inside no remembered
/// view has not been looked at, so the scans cannot show what is there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorView {
    pub origin: Vec3,
    /// Heading of the view's axis (rad, about +z from +x).
    pub heading: f32,
    /// Half the horizontal field of view (rad); ≥ π is all-round.
    pub half_fov: f32,
    /// Range (m).
    pub range: f32,
    /// Nearer than this (m, horizontally) the view did not cover the height it is used at: a scan
    /// from another height sees that height only where its vertical field of view reaches it
    /// (`|Δz| / tan(half the vertical FOV)`). 0 = the whole sector.
    pub min_range: f32,
}

/// What a planner sees at one replan. All vectors in the ego frame.
pub struct PlannerInput<'a> {
    pub frame: EgoFrame,
    pub uav: UavState,
    /// Target positions, oldest → newest (the last is the current target), spacing `dt`.
    pub target_history: &'a [Vec3],
    /// Local obstacle points (≤ M).
    pub obstacles: &'a [Vec3],
    /// The fields of view the obstacle points were scanned in (empty: unknown, or all-round sensing
    /// that sees everything within R_obs).
    pub views: &'a [SensorView],
    pub futures: &'a TargetFutures,
    pub dt: f32,
    pub horizon: usize,
    pub k_exec: usize,
    pub limits: Limits,
    pub replan_index: usize,
    pub noise_seed: u64,
}

/// A trajectory planner: H ego-frame waypoints p_{t+1..t+H} at spacing Δt.
pub trait Planner: Send {
    fn name(&self) -> &str;
    /// Called at the start of every episode (clears warm starts).
    fn reset(&mut self) {}
    fn plan(&mut self, input: &PlannerInput) -> Result<Vec<Vec3>>;
    /// Extra obstacle clearance (m) on top of the planner's own safety distances. The benchmark
    /// executes plans exactly (margin 0); a real vehicle tracks its setpoints with some error, and
    /// `companion run` adds its `planning.clearance_margin_m` here. Planners without a clearance
    /// notion (direct-chase, the unrepaired flow planners) ignore it.
    fn set_clearance_margin(&mut self, _margin: f32) {}
    /// The longest step (m) the safety repair may leave between consecutive waypoints of the
    /// executable prefix (it never lengthens one beyond this): `companion run` passes its plan check's
    /// bound when `planning.repair_max_step` is on. Planners without a repair ignore it.
    fn set_max_step(&mut self, _max_step: f32) {}
    /// Extra clearance with the speed a waypoint is flown at, on top of the margin above
    /// (`companion run`'s `planning.clearance_per_speed_s`). Planners without a repair ignore it.
    fn set_speed_clearance(&mut self, _speed: Option<crate::speed_clearance::SpeedClearance>) {}
    /// How far inside the given views (`PlannerInput::views`) the planner's repair keeps its
    /// executable prefix (m), if it does: `companion run`'s plan shaping then keeps to seen space too.
    fn unseen_margin(&self) -> Option<f32> {
        None
    }
}

/// Check a plan: exactly `horizon` finite waypoints.
pub fn validate_plan(plan: &[Vec3], horizon: usize) -> Result<()> {
    if plan.len() != horizon {
        return Err(CoreError::InvalidPlan(format!("{} waypoints, expected {horizon}", plan.len())));
    }
    if let Some(i) = plan.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(CoreError::InvalidPlan(format!("waypoint {i} is not finite")));
    }
    Ok(())
}
