//! Errors of this crate.

use crate::config::ConfigError;

/// Why a freespace map could not be built, read or checked.
#[derive(Debug, thiserror::Error)]
pub enum FreespaceError {
    /// A setting is out of range.
    #[error("invalid setting {0}")]
    Config(#[from] ConfigError),
    /// Two grids (or a grid and a setting) disagree on their size.
    #[error("grid size mismatch: expected {expected}×{expected} cells, got {got}")]
    SizeMismatch {
        /// Cells per side expected.
        expected: usize,
        /// What was found (cells per side, or the number of values for flat data).
        got: usize,
    },
    /// A stored cell value is not one of the documented states.
    #[error("invalid {what} value {value} at row {row}, column {col}")]
    InvalidValue {
        /// `"freespace"` or `"raw"`.
        what: &'static str,
        /// The value read.
        value: u8,
        /// Row of the cell.
        row: usize,
        /// Column of the cell.
        col: usize,
    },
    /// A PNG could not be encoded or decoded, or is not an 8-bit grey square.
    #[error("freespace PNG: {0}")]
    Png(String),
}
