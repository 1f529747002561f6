//! # fafp-plan — the planning methods
//!
//! Pure (no I/O, no clock, no threads): one replan in, one plan out.
//!
//! | module | in | out |
//! |---|---|---|
//! | [`observe`] | vehicle state, target trail, obstacle points, [`fafp_types::protocol::ReplanSetup`] | the ego-frame observation; then futures and a validated plan |
//! | [`local_points`] | an obstacle point cloud + the ego frame | ≤ M ego-frame points within R_obs |
//! | [`predictor`] | target history | K constant-velocity / constant-turn futures with logits |
//! | [`follow_prior`] | UAV state + target path | the obstacle-blind follow trajectory (Future-MPC's reference, the flow networks' normalisation centre) |
//! | [`flow`] | a [`flow::Denoiser`] + the planner input | the flow sampler with RSEPSS and the prefix guard in every step, and the SafeFlow / SafeFlowMatcher / post-hoc variants |
//! | [`safety`] | ego-frame obstacle points | fitted obstacle models, clearances, the prefix flyability check |
//! | [`method`] | a preset name or a method file | the typed [`method::Method`] a benchmark row and a flight both run |
//! | [`planners`] | the planner input | Future-MPC, direct-chase, follow-prior |
//! | [`smoothing`] | a plan + the obstacle model | the clearance-preserving smoothing and easing of a plan |
//! | [`flight_shaping`] | a method's `[shaping]` or the flight config's `[planning]` | everything flight does to a method's plans (margin, smoothing, easing, trail guide), as data the benchmark runs too |
//! | [`trail_guide`] | the target's trail + obstacle points | the trail sample to follow while the target is hidden |
//! | [`execution`] | a plan | how a stream samples it; where the next replan starts |
//!
//! The learned networks (fafp-flow-net, fafp-predictor-net) implement the traits of fafp-types and
//! plug in here; the benchmark (fafp-bench) and the flight runtime (fafp-runtime) both call [`observe`].

pub mod catch_up;
pub mod execution;
pub mod flight_shaping;
pub mod flow;
pub mod follow_prior;
pub mod local_points;
pub mod method;
pub mod observe;
pub mod planners;
pub mod predictor;
pub mod safety;
pub mod smoothing;
pub mod trail_guide;
