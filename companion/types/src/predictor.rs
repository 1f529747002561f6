//! What a target predictor is given and what it returns: K futures with confidence logits
//! (the constant-velocity predictor lives in fafp-plan, the Mamba one in fafp-predictor-net).
use crate::error::Result;
use crate::vehicle::UavState;
use crate::Vec3;

/// K target-future hypotheses over H steps with confidence logits (ego frame unless stated).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TargetFutures {
    pub hypotheses: Vec<Vec<Vec3>>,
    pub logits: Vec<f32>,
}

impl TargetFutures {
    /// Index of the most confident hypothesis.
    pub fn best(&self) -> usize {
        self.logits.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| i).unwrap_or(0)
    }

    /// Softmax of the logits.
    pub fn probabilities(&self) -> Vec<f32> {
        let m = self.logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let e: Vec<f32> = self.logits.iter().map(|l| (l - m).exp()).collect();
        let s: f32 = e.iter().sum();
        e.iter().map(|x| x / s).collect()
    }

    pub fn is_finite(&self) -> bool {
        self.logits.iter().all(|x| x.is_finite()) && self.hypotheses.iter().flatten().all(|p| p.iter().all(|x| x.is_finite()))
    }
}

/// What a predictor sees. All vectors in the ego frame.
pub struct PredictorInput<'a> {
    pub target_history: &'a [Vec3],
    pub obstacles: &'a [Vec3],
    pub uav: UavState,
    pub dt: f32,
    pub horizon: usize,
    pub k: usize,
}

/// Target-motion predictor: K futures with logits.
pub trait Predictor: Send + Sync {
    fn name(&self) -> &str;
    fn predict(&self, input: &PredictorInput) -> Result<TargetFutures>;
}
