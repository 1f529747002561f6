//! Errors of the predictor network crate.
use thiserror::Error;

#[derive(Debug, Error)]
pub enum NetError {
    /// A candle operation failed (shapes, devices).
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// A JSON config / statistics file or a data record that does not parse.
    #[error("{path}: {reason}")]
    Parse { path: String, reason: String },
    /// A weight file whose tensors do not match the model the config describes.
    #[error("weights {path}: {reason}")]
    Weights { path: String, reason: String },
    /// Input that cannot be turned into model features.
    #[error("invalid input: {0}")]
    Input(String),
    /// Training data problems (empty split, too few records).
    #[error("data: {0}")]
    Data(String),
}

pub type Result<T> = std::result::Result<T, NetError>;

pub(crate) fn io_err(path: &std::path::Path, source: std::io::Error) -> NetError {
    NetError::Io { path: path.display().to_string(), source }
}
