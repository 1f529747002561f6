//! The error type the planning crates share.
use thiserror::Error;

#[derive(Debug, Error)]
pub enum CoreError {
    /// A mission file that does not parse (syntax, unknown key, wrong type).
    #[error("mission parse error: {0}")]
    MissionParse(String),
    /// A mission value outside its allowed range; names the field.
    #[error("invalid mission field `{field}`: {reason}")]
    MissionField { field: String, reason: String },
    /// A flight setting outside its allowed range; names the field.
    #[error("invalid `{field}`: {reason}")]
    SetupField { field: String, reason: String },
    /// An episode index past the end of the mission's episode list.
    #[error("episode {episode} out of range: mission `{mission}` has {episodes} episodes")]
    EpisodeRange { mission: String, episode: usize, episodes: usize },
    /// A scene whose target path could not be generated (counted as a skip).
    #[error("target path generation failed: {0}")]
    TargetPath(String),
    /// A planner output that is not H finite waypoints.
    #[error("invalid plan: {0}")]
    InvalidPlan(String),
    /// Non-finite or malformed input to a pure function.
    #[error("invalid input: {0}")]
    InvalidInput(String),
}

pub type Result<T> = std::result::Result<T, CoreError>;

/// `Err((field, why))` for the first of `fields` that is not a finite number >= 0: the range check of
/// config fields whose zero means "off".
pub fn non_negative(fields: &[(&'static str, f32)]) -> std::result::Result<(), (&'static str, String)> {
    match fields.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some((field, v)) => Err((field, format!("must be a finite number >= 0, got {v}"))),
        None => Ok(()),
    }
}
