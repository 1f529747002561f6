//! Conditional flow sampling with safety in the loop.
//!
//! A learned network implements [`Denoiser`] (it predicts the clean trajectory x̂1 from a flow state
//! x_λ); [`sampler`] runs the paper's 12-step linear-path sampler around it with a pluggable safety
//! mechanism: none, RSEPSS embedded in every step (`ours`), RSEPSS once after sampling, SafeFlow's
//! per-step CBF correction, or SafeFlowMatcher's prediction–correction. Everything here is pure;
//! a dummy denoiser tests the loop without a network.
pub mod prefix_guard;
pub mod rsepss;
pub mod sampler;
pub mod selection;

use fafp_types::error::Result;
use fafp_types::planner::PlannerInput;
use fafp_types::Vec3;

/// A clean-trajectory (x-pred) flow network, or a v-pred one exposed through the same interface
/// (x̂1 = x_λ + (1 − λ)·v̂). All trajectories are H ego-frame waypoints in metres.
pub trait Denoiser: Send {
    fn name(&self) -> &str;
    /// Encode the per-replan condition (obstacles, motion context, futures); called once per replan
    /// so that condition tokens (and attention keys/values) are reused across the sampling steps.
    fn condition(&mut self, input: &PlannerInput) -> Result<()>;
    /// Predicted clean trajectory from flow state `x` at flow time `lambda` ∈ [0, 1).
    fn predict_clean(&mut self, x: &[Vec3], lambda: f32) -> Result<Vec<Vec3>>;
    /// Per-waypoint, per-axis standard deviation (m) of the initial noise x0, as used in training.
    fn noise_std(&self, horizon: usize) -> Vec<Vec3>;
    /// Per-waypoint centre (m) of the initial noise; may depend on the current condition (a learned
    /// planner centres it on its normalisation: the follow prior plus the mean residual).
    fn noise_mean(&self, horizon: usize) -> Vec<Vec3> {
        vec![Vec3::zeros(); horizon]
    }
}
