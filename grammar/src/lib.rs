//! The `.ema` language front end: the pest grammar (`ema.pest`), the AST with
//! byte spans, and diagnostics as plain data.

pub mod ast;
pub mod diag;
pub mod explain;
pub mod parser;

pub use diag::{did_you_mean, Code, Diagnostic, Severity, Span};
pub use parser::{is_path, parse, parse_unit};
