//! The library's error type.

/// Everything that can go wrong in `ecodrive-core` on user input.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value outside its allowed range.
    #[error("{field} = {value} is out of range: {range}")]
    OutOfRange {
        field: String,
        value: String,
        range: String,
    },
    /// A configuration file that does not parse (unknown keys included).
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A scenario name that is not of the form `C30S20`.
    #[error("invalid scenario {name:?}: {reason}")]
    Scenario { name: String, reason: String },
    /// A malformed speed trace given to the energy model.
    #[error("trace line {line}: {reason}")]
    Trace { line: usize, reason: String },
    /// An action index outside the hybrid agent's 13 actions.
    #[error("action {index} is not one of the agent's actions 0..13")]
    Action { index: usize },
    /// An environment used out of order (a step before reset or after the episode ended).
    #[error("environment: {0}")]
    Env(String),
    /// The camera asked for a frame while the ego is not on the road.
    #[error("the camera needs the ego on the road")]
    NoEgo,
    /// Network weights or their manifest that cannot be used (feature `nn`).
    #[error("weights: {0}")]
    Weights(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn range(field: impl Into<String>, value: impl ToString, range: &str) -> Self {
        Error::OutOfRange {
            field: field.into(),
            value: value.to_string(),
            range: range.to_string(),
        }
    }
}
