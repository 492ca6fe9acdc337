//! Descriptor-system numerics. Nothing here knows of the `.ema` language.

pub mod annihilator;
pub mod complex;
pub mod coprime;
pub mod cover;
pub mod decouple;
pub mod descriptor;
pub mod equations;
pub mod error;
pub mod inspect;
pub mod linalg;
pub mod minreal;
pub mod pencil;
pub mod rational;
pub mod schur;
pub mod tolerances;

pub use descriptor::{DescriptorSystem, InputGroups};
pub use error::NumError;
pub use tolerances::{RankMethod, Tolerances};
pub mod hull;
pub mod nullspace;
pub mod ops;
pub mod realization;

pub use realization::{gir, gminreal, gss2ss};
pub mod discretize;
pub mod norms;
pub mod reduction;
pub mod region;
pub mod split;
