//! The one error type of this crate. Every variant names where the problem is: the file (or
//! the `origin` string given for in-memory input), the field, and what is wrong with it.

use tagalong_core::TopoError;

/// Why a map could not be read, validated or written.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The file could not be read.
    #[error("{origin}: cannot read: {source}")]
    Read {
        origin: String,
        #[source]
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("{origin}: cannot write: {source}")]
    Write {
        origin: String,
        #[source]
        source: std::io::Error,
    },
    /// The text is not YAML (syntax error, duplicate key, …).
    #[error("{origin}: invalid YAML: {message}")]
    Yaml { origin: String, message: String },
    /// A field is missing, unknown, of the wrong type or out of range.
    #[error("{origin}: field `{field}`: {problem}")]
    Field {
        origin: String,
        field: String,
        problem: String,
    },
    /// The occupancy image is missing, unreadable or malformed.
    #[error("{origin}: image {image:?}: {problem}")]
    Image {
        origin: String,
        image: String,
        problem: String,
    },
    /// The topological map failed core's validation (the field is in the source).
    #[error("{origin}: {source}")]
    Topo {
        origin: String,
        #[source]
        source: TopoError,
    },
    /// A grid that cannot be written as a map_server map (zero size, bad resolution, …).
    #[error("{origin}: cannot save grid: {problem}")]
    InvalidGrid { origin: String, problem: String },
    /// `builtin_world` was asked for a name it does not know.
    #[error("unknown built-in world {name:?} (known: {known})")]
    UnknownWorld { name: String, known: String },
}

impl MapError {
    pub(crate) fn field(
        origin: &str,
        field: impl Into<String>,
        problem: impl Into<String>,
    ) -> Self {
        MapError::Field {
            origin: origin.to_string(),
            field: field.into(),
            problem: problem.into(),
        }
    }
}
