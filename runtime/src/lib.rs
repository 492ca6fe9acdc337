//! fdic runtime: the reference implementation of a verified filter bank's
//! discrete step and decision logic ([`monitor`]), which generated C and
//! Rust code is tested against. The nonlinear simulator, scenarios and fault
//! injection will live here too (see the architecture). It depends on the
//! compiler's model IR and bank types only.

// The reference step is written index for index like the generated code
// it is the oracle of (the same sums in the same order).
#![allow(clippy::needless_range_loop)]

pub mod compiled;
pub mod dopri;
pub mod integrate;
pub mod monitor;
pub mod ode;
pub mod radau;
pub mod simulate;
pub mod validate;

pub use monitor::{Decision, Monitor, StepOutput, StepStatus};
