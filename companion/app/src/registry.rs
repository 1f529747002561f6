//! Every planner and predictor the binary can run, by name (one place to register a new one).
use anyhow::{anyhow, Result};
use fafp_core::planners;
use fafp_core::predictor::ConstantVelocityPredictor;
use fafp_core::rollout::{Planner, Predictor};

pub fn planner_names() -> Vec<&'static str> {
    planners::NAMES.to_vec()
}

pub fn make_planner(name: &str) -> Result<Box<dyn Planner>> {
    planners::make(name).ok_or_else(|| anyhow!("unknown method `{name}` (available: {})", planner_names().join(", ")))
}

/// The predictor every method shares (the paper: same target predictor for all methods).
pub fn make_predictor() -> Box<dyn Predictor> {
    Box::new(ConstantVelocityPredictor::default())
}
