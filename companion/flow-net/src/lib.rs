//! # fafp-flow-net — the FAFP conditional flow planner network (candle)
//!
//! | module | purpose |
//! |---|---|
//! | [`config`] | presets (`compact`, `paper`, `tiny`), variant, normalisation statistics |
//! | [`features`] | raw inputs → scaled fixed-size features (shared by training and inference) |
//! | [`nn`], [`model`] | layers and the flow Transformer (+ gated future adapter) |
//! | [`fast`] | the same network for single-sample inference without candle's per-op overhead |
//! | [`checkpoint`] | safetensors + JSON sidecar; strict name/shape checks on load |
//! | [`data`], [`batch`] | expert JSONL → samples → tensors |
//! | [`optim`], [`train`] | AdamW + clipping, the resumable training loop |
//! | [`planner`] | `Denoiser` / `Planner` implementations over `fafp_plan::flow::sampler` |
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod error;
pub mod fast;
pub mod features;
pub mod model;
pub mod nn;
#[cfg(feature = "train")]
pub mod optim;
pub mod planner;
#[cfg(feature = "train")]
pub mod train;

pub use checkpoint::Model;
pub use config::{Config, NormStats, Variant};
pub use error::{FlowNetError, Result};
pub use planner::{weights_dir, FlowDenoiser, FlowPlanner, PLANNER_NAMES};
