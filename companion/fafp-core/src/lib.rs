//! # fafp-core — the pure planning core of FAFP
//!
//! Everything the paper's benchmark needs, with no I/O, no clocks of its own and no threads:
//!
//! | module | in | out |
//! |---|---|---|
//! | [`mission`] | mission TOML text | validated [`mission::Mission`] |
//! | [`scene`] | mission + episode index | deterministic [`scene::Scene`] (obstacles, target path, UAV start, surface cloud) |
//! | [`geometry`] | obstacle primitives | hard-collision distance queries (parry3d) |
//! | [`perception`] | scene cloud + UAV pose | ego-frame local obstacle points (R_obs, M) |
//! | [`predictor`] | target history | K target-future hypotheses with logits |
//! | [`follow_prior`] | UAV state + target path | obstacle-blind follow trajectory (Future-MPC reference, flow normalisation centre) |
//! | [`planners`] | [`rollout::PlannerInput`] | H waypoints |
//! | [`rollout`] | scene + planner + predictor + clock | executed states, per-replan records |
//! | [`metrics`] | executed episodes | ADE, FDE, CR, jerk, STT@r, STR@r, time; bootstrap CIs |
//!
//! World frame: ENU (x east, y north, z up), metres, f32. See docs/INTERFACES.md.

pub mod contact_diagnosis;
pub mod ego;
pub mod error;
pub mod expert;
pub mod feasibility;
pub mod flow;
pub mod follow_prior;
pub mod geometry;
pub mod metrics;
pub mod mission;
pub mod perception;
pub mod planners;
pub mod predictor;
pub mod rng;
pub mod rollout;
pub mod scene;
pub mod smoothing;
pub mod target_path;
pub mod tracking;
pub mod trail_guide;

pub use error::{CoreError, Result};

/// 3-vector in the world or ego frame (metres).
pub type Vec3 = nalgebra::Vector3<f32>;
