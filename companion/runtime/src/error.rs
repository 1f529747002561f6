//! Error type of the runtime library (the binary wraps it in `anyhow`).
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RuntimeError {
    /// A config file that does not parse (syntax, unknown key, wrong type).
    #[error("config parse error: {0}")]
    ConfigParse(String),
    /// A config value outside its allowed range; names the field.
    #[error("invalid config field `{field}`: {reason}")]
    ConfigField { field: String, reason: String },
    #[error("mavlink: {0}")]
    Mavlink(String),
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("mcap log: {0}")]
    Log(String),
    #[error("planner: {0}")]
    Planner(String),
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

pub type Result<T> = std::result::Result<T, RuntimeError>;

pub(crate) fn field_err(field: &str, reason: impl Into<String>) -> RuntimeError {
    RuntimeError::ConfigField { field: field.into(), reason: reason.into() }
}
