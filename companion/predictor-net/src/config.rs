//! Model configuration (stored with the weights) and its presets.
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// History length L (tokens).
    pub history: usize,
    /// Prediction horizon H (steps).
    pub horizon: usize,
    /// Number of hypotheses K.
    pub k: usize,
    /// Sample spacing (s).
    pub dt: f32,
    /// Model width.
    pub d_model: usize,
    /// Mamba layers.
    pub n_layers: usize,
    /// SSM state size N per channel.
    pub d_state: usize,
    /// Inner expansion factor of the Mamba block.
    pub expand: usize,
    /// Depthwise causal conv kernel.
    pub d_conv: usize,
    /// Rank of the Δ projection.
    pub dt_rank: usize,
    /// PointNet width for the obstacle encoder.
    pub d_point: usize,
    /// Hidden width of the output head.
    pub d_head: usize,
    /// Obstacle points used (≤ the observation cap).
    pub max_points: usize,
}

impl Config {
    /// The shipped model: d 64, 2 Mamba layers, state 8.
    pub fn small() -> Self {
        Config { history: 16, horizon: 64, k: 4, dt: 0.2, d_model: 64, n_layers: 2, d_state: 8, expand: 2, d_conv: 4, dt_rank: 4, d_point: 64, d_head: 128, max_points: 256 }
    }

    /// A tiny model for tests.
    pub fn tiny() -> Self {
        Config { history: 16, horizon: 64, k: 4, dt: 0.2, d_model: 16, n_layers: 1, d_state: 4, expand: 2, d_conv: 4, dt_rank: 2, d_point: 16, d_head: 32, max_points: 32 }
    }

    pub fn d_inner(&self) -> usize {
        self.expand * self.d_model
    }
}
