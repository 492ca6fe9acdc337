//! The fdic compiler core: lowering of `.ema` models to a flat symbolic model,
//! symbolic differentiation and linearization, and descriptor-system numerics.

// Numerical kernels index matrices explicitly (the math reads that way);
// constant folding compares against exact literals in guards on purpose.
#![allow(
    clippy::needless_range_loop,
    clippy::redundant_guards,
    clippy::type_complexity,
    clippy::should_implement_trait
)]

pub mod bank;
pub mod check;
pub mod codegen;
pub mod expr;
pub mod fdi;
pub mod fdispec;
pub mod fnv;
pub mod linearize;
pub mod lower;
pub mod model;
pub mod modelset;
pub mod numerics;
pub mod pipeline;
pub mod rng;
pub mod scenario;
pub mod session;
pub mod structure;
pub mod tune;
pub mod units;

pub use linearize::{linearize, solve_point, Linearization};
pub use lower::lower;
