//! Model configuration: named presets and the variant (base / v-pred / gated adapter).
use crate::error::{FlowNetError, Result};
use serde::{Deserialize, Serialize};

/// Which network is trained / served.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// x-pred, future information only pooled into the condition tokens (no adapter).
    Base,
    /// v-pred: the head predicts v = x1 − x0; exposed as x̂1 = x_λ + (1 − λ)·v̂.
    Vpred,
    /// x-pred base (frozen) + gated future adapter on the last block.
    Adapter,
}

impl Variant {
    pub fn as_str(&self) -> &'static str {
        match self {
            Variant::Base => "base",
            Variant::Vpred => "vpred",
            Variant::Adapter => "adapter",
        }
    }
}

/// Centre of the trajectory normalisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Prior {
    /// x_n = (x − mean_k) / std_k: the network generates whole trajectories.
    None,
    /// x_n = (x − prior(c) − mean_k) / std_k with the obstacle-blind follow prior of the most
    /// confident future: the network generates the expert's deviation from simple following.
    Follow,
}

/// Which future the gated adapter's horizon-aligned tokens carry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdapterFuture {
    /// The most confident hypothesis (the default; every network written before this choice).
    #[default]
    Top1,
    /// The confidence-weighted mean of the K hypotheses: the expected future, which on v2 is
    /// nearer the truth than the most confident hypothesis, the best of four in only ~31 % of records.
    Mean,
}

/// Architecture hyper-parameters; stored with the weights (sidecar JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub preset: String,
    pub d_model: usize,
    pub layers: usize,
    pub heads: usize,
    pub ffn_mult: usize,
    /// Planning horizon H (waypoints).
    pub horizon: usize,
    /// Trajectory tokens; each carries horizon / traj_tokens consecutive waypoints.
    pub traj_tokens: usize,
    /// Target history length L.
    pub history: usize,
    /// History samples per motion-context token.
    pub history_chunk: usize,
    /// Obstacle points kept (nearest first), ≤ 128.
    pub obs_points: usize,
    /// Points max-pooled into one obstacle token (obs_points / obs_group tokens).
    pub obs_group: usize,
    /// Hidden width of the per-point encoder.
    pub point_hidden: usize,
    /// Future hypotheses K used.
    pub futures: usize,
    /// Gated adapter: bottleneck width, residual-scale cap, future dropout, prefix length.
    pub adapter_bottleneck: usize,
    pub adapter_alpha_max: f32,
    pub adapter_future_dropout: f32,
    pub adapter_prefix: usize,
    /// The future the adapter reads (absent in older sidecars: the most confident one).
    #[serde(default)]
    pub adapter_future: AdapterFuture,
    /// Feature scales (m, m/s, m/s²) applied to the condition inputs.
    pub pos_scale: f32,
    pub vel_scale: f32,
    pub acc_scale: f32,
    pub dt: f32,
    /// Normalisation centre (see [`Prior`]).
    pub prior: Prior,
}

impl Config {
    /// d 128, 4 layers, 4 heads, 16 trajectory tokens of 4 waypoints, 32 obstacle tokens.
    pub fn compact() -> Self {
        Config {
            preset: "compact".into(),
            d_model: 128,
            layers: 4,
            heads: 4,
            ffn_mult: 4,
            horizon: 64,
            traj_tokens: 16,
            history: 16,
            history_chunk: 4,
            obs_points: 128,
            obs_group: 4,
            point_hidden: 64,
            futures: 4,
            adapter_bottleneck: 64,
            adapter_alpha_max: 0.015,
            adapter_future_dropout: 0.05,
            adapter_prefix: 4,
            adapter_future: AdapterFuture::Top1,
            pos_scale: 10.0,
            vel_scale: 4.0,
            acc_scale: 5.0,
            dt: 0.2,
            prior: Prior::Follow,
        }
    }

    /// The paper's size: d 256, 6 layers, 8 heads, 64 trajectory tokens, 128 obstacle tokens.
    pub fn paper() -> Self {
        Config {
            preset: "paper".into(),
            d_model: 256,
            layers: 6,
            heads: 8,
            traj_tokens: 64,
            obs_group: 1,
            ..Config::compact()
        }
    }

    /// A tiny preset for tests (seconds to train a few steps).
    pub fn tiny() -> Self {
        Config {
            preset: "tiny".into(),
            d_model: 32,
            layers: 2,
            heads: 2,
            ffn_mult: 2,
            obs_points: 32,
            obs_group: 4,
            point_hidden: 16,
            adapter_bottleneck: 8,
            ..Config::compact()
        }
    }

    pub fn preset(name: &str) -> Result<Self> {
        match name {
            "compact" => Ok(Config::compact()),
            "paper" => Ok(Config::paper()),
            "tiny" => Ok(Config::tiny()),
            _ => Err(FlowNetError::Config(format!(
                "unknown preset `{name}` (compact, paper, tiny)"
            ))),
        }
    }

    pub fn waypoints_per_token(&self) -> usize {
        self.horizon / self.traj_tokens
    }
    pub fn obs_tokens(&self) -> usize {
        self.obs_points / self.obs_group
    }
    pub fn history_tokens(&self) -> usize {
        self.history / self.history_chunk
    }
    /// Obstacle + motion (1 UAV + history chunks) + pooled future tokens.
    pub fn cond_tokens(&self) -> usize {
        self.obs_tokens() + 1 + self.history_tokens() + self.futures
    }

    // `%` rather than `is_multiple_of` keeps the workspace's rust-version (1.85).
    #[allow(clippy::manual_is_multiple_of)]
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(FlowNetError::Config(m));
        if self.d_model == 0 || self.heads == 0 || self.d_model % self.heads != 0 {
            return bad(format!(
                "d_model {} must be a positive multiple of heads {}",
                self.d_model, self.heads
            ));
        }
        if self.traj_tokens == 0 || self.horizon % self.traj_tokens != 0 {
            return bad(format!(
                "horizon {} must be a multiple of traj_tokens {}",
                self.horizon, self.traj_tokens
            ));
        }
        if self.history_chunk == 0 || self.history % self.history_chunk != 0 {
            return bad(format!(
                "history {} must be a multiple of history_chunk {}",
                self.history, self.history_chunk
            ));
        }
        if self.obs_group == 0
            || self.obs_points == 0
            || self.obs_points % self.obs_group != 0
            || self.obs_points > 128
        {
            return bad(format!(
                "obs_points {} (≤ 128) must be a multiple of obs_group {}",
                self.obs_points, self.obs_group
            ));
        }
        if self.futures == 0 || self.layers == 0 {
            return bad("futures and layers must be positive".into());
        }
        if !(self.pos_scale > 0.0 && self.vel_scale > 0.0 && self.acc_scale > 0.0 && self.dt > 0.0)
        {
            return bad("feature scales and dt must be positive".into());
        }
        Ok(())
    }
}

/// Trajectory normalisation: x_n = (x − c_k − mean_k) / std_k per waypoint k and axis, where c is the
/// per-sample centre (the follow prior, or zero; see [`Prior`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormStats {
    /// H × 3 mean of the expert waypoints minus their centre (ego frame, m).
    pub mean: Vec<[f32; 3]>,
    /// H × 3 standard deviation (m) around that mean, floored at [`NormStats::STD_FLOOR`].
    pub std: Vec<[f32; 3]>,
}

impl NormStats {
    /// Smallest std (m): early waypoints are nearly determined by the UAV state, and the noise a
    /// sampler draws there must not vanish.
    pub const STD_FLOOR: f32 = 0.02;

    pub fn identity(horizon: usize) -> Self {
        NormStats {
            mean: vec![[0.0; 3]; horizon],
            std: vec![[1.0; 3]; horizon],
        }
    }

    /// Statistics of a set of H-waypoint trajectories (already minus their centres).
    pub fn fit(trajs: &[&[[f32; 3]]], horizon: usize) -> Result<Self> {
        if trajs.is_empty() {
            return Err(FlowNetError::Data(
                "no trajectories to fit normalisation statistics".into(),
            ));
        }
        let n = trajs.len() as f64;
        let mut mean = vec![[0f64; 3]; horizon];
        for t in trajs {
            for (k, p) in t.iter().take(horizon).enumerate() {
                for a in 0..3 {
                    mean[k][a] += p[a] as f64 / n;
                }
            }
        }
        let mut var = vec![[0f64; 3]; horizon];
        for t in trajs {
            for (k, p) in t.iter().take(horizon).enumerate() {
                for a in 0..3 {
                    var[k][a] += (p[a] as f64 - mean[k][a]).powi(2) / n;
                }
            }
        }
        Ok(NormStats {
            mean: mean.iter().map(|m| m.map(|x| x as f32)).collect(),
            std: var
                .iter()
                .map(|v| v.map(|x| (x.sqrt() as f32).max(Self::STD_FLOOR)))
                .collect(),
        })
    }

    pub fn validate(&self, horizon: usize) -> Result<()> {
        if self.mean.len() != horizon || self.std.len() != horizon {
            return Err(FlowNetError::Config(format!(
                "normalisation mean / std have {} / {} waypoints, horizon is {horizon}",
                self.mean.len(),
                self.std.len()
            )));
        }
        if !self.std.iter().flatten().all(|s| s.is_finite() && *s > 0.0)
            || !self.mean.iter().flatten().all(|m| m.is_finite())
        {
            return Err(FlowNetError::Config(
                "normalisation statistics not finite/positive".into(),
            ));
        }
        Ok(())
    }
}
