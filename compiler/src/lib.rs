//! The fdic compiler core: lowering of `.ema` models to a flat symbolic model,
//! symbolic differentiation and linearization, and descriptor-system numerics.

pub mod expr;
pub mod linearize;
pub mod lower;
pub mod model;
pub mod numerics;
pub mod structure;
pub mod units;

pub use linearize::{linearize, solve_point, Linearization};
pub use lower::lower;
