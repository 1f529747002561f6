//! Error type of the flow-planner network crate.
use thiserror::Error;

#[derive(Debug, Error)]
pub enum FlowNetError {
    /// A weight file that cannot be read or parsed.
    #[error("weight file `{path}`: {reason}")]
    WeightFile { path: String, reason: String },
    /// A tensor missing from, extra in, or with the wrong shape in a weight file.
    #[error("weight file `{path}`: tensor `{tensor}`: {reason}")]
    Tensor {
        path: String,
        tensor: String,
        reason: String,
    },
    /// A sidecar (config + normalisation statistics) that is missing, unparsable or inconsistent.
    #[error("model sidecar `{path}`: {reason}")]
    Sidecar { path: String, reason: String },
    /// Invalid configuration value.
    #[error("invalid config: {0}")]
    Config(String),
    /// Training data problem (unreadable file, no usable records).
    #[error("data: {0}")]
    Data(String),
    /// Non-finite or malformed inference input.
    #[error("invalid input: {0}")]
    Input(String),
    #[error("i/o `{path}`: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("tensor op: {0}")]
    Candle(#[from] candle_core::Error),
}

pub type Result<T> = std::result::Result<T, FlowNetError>;

impl From<FlowNetError> for fafp_types::CoreError {
    fn from(e: FlowNetError) -> Self {
        fafp_types::CoreError::InvalidInput(format!("flow network: {e}"))
    }
}

pub(crate) fn io_err(path: &std::path::Path, source: std::io::Error) -> FlowNetError {
    FlowNetError::Io {
        path: path.display().to_string(),
        source,
    }
}
