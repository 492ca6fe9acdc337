//! The error type of the numerics: what failed, and why, in words a control
//! engineer can act on.

use std::fmt;

#[derive(Clone, Debug, PartialEq)]
pub enum NumError {
    /// A matrix equation has no unique solution (eigenvalue condition violated).
    NotUniquelySolvable {
        equation: &'static str,
        detail: String,
    },
    /// Shapes do not fit.
    Dimension(String),
    /// An operation is not defined for this system (e.g. inverse of a non-square system).
    Undefined(String),
    /// A reordering or pole assignment step would lose accuracy.
    IllConditioned(String),
}

impl fmt::Display for NumError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NumError::NotUniquelySolvable { equation, detail } => {
                write!(
                    f,
                    "the {equation} equation has no unique solution: {detail}"
                )
            }
            NumError::Dimension(s) => write!(f, "dimension mismatch: {s}"),
            NumError::Undefined(s) => write!(f, "{s}"),
            NumError::IllConditioned(s) => write!(f, "ill-conditioned: {s}"),
        }
    }
}

impl std::error::Error for NumError {}
