//! # fafp-types — what the FAFP crates share
//!
//! | module | what |
//! |---|---|
//! | [`planner`] | the [`planner::Planner`] trait, its ego-frame input, the plan check |
//! | [`predictor`] | the [`predictor::Predictor`] trait: K target futures with confidence logits |
//! | [`vehicle`] | the vehicle's kinematic state and limits |
//! | [`protocol`] | the replan protocol's numbers and what a replan needs of the vehicle ([`protocol::ReplanSetup`]) |
//! | [`ego`] | the ego frame every planner works in |
//! | [`rng`] | the seeded random numbers every deterministic part draws from |
//! | [`speed_clearance`] | the extra obstacle clearance a waypoint gets for the speed it is flown at |
//! | [`error`] | the error type of the planning crates |
//!
//! World frame: ENU (x east, y north, z up), metres, f32. See docs/INTERFACES.md.

pub mod ego;
pub mod error;
pub mod planner;
pub mod predictor;
pub mod protocol;
pub mod rng;
pub mod speed_clearance;
pub mod vehicle;

pub use error::{CoreError, Result};

/// 3-vector in the world or ego frame (metres).
pub type Vec3 = nalgebra::Vector3<f32>;
