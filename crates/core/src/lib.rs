//! # ringaug core
//!
//! The vocabulary under the stages: types every crate of the workspace speaks, with no stage's
//! logic. Today the dense grid ([`grid::Grid`]) that depth maps, masks and id images are held
//! in, and the square morphology the decomposition and the database reader share.

pub mod grid;

pub use grid::Grid;
