//! The fdic compiler core: lowering of `.ema` models to a flat symbolic model,
//! symbolic differentiation and linearization, and descriptor-system numerics.

pub mod expr;
pub mod model;
pub mod numerics;
pub mod units;
