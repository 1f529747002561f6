//! FAFP Mamba-style target-motion predictor (K futures with confidence logits) in candle: one
//! model definition serves training and inference; config + normalisation statistics travel with
//! the weights.
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod error;
pub mod fast;
pub mod features;
pub mod mamba;
pub mod model;
pub mod predictor;
pub mod probe;
pub mod stats;
pub mod synthetic;
pub mod tracks_file;
pub mod train;

pub use config::Config;
pub use error::{NetError, Result};
pub use predictor::{load_default, LearnedPredictor};
