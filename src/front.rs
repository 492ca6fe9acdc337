//! What every command needs before its own work: a model file read and
//! parsed, a specification named on the command line found, and run end to
//! end ([`fdic_compiler::pipeline::run`]) with its diagnostics rendered.
//! Commands use this module, never one another.

use crate::{read, report, MODEL_ERROR, USAGE};
pub use fdic_compiler::pipeline::{AnalyzeOptions, Outcome, PipelineError};
use std::io::Write;

/// The tool version written into banks and generated sources.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Run one specification end to end ([`fdic_compiler::pipeline::run`]).
/// `Err` carries the exit code (diagnostics written).
pub(crate) fn run_spec(
    path: &str,
    src: &str,
    file: &fdic_grammar::ast::File,
    name: &str,
    run: AnalyzeOptions,
    err: &mut dyn Write,
) -> Result<Outcome, i32> {
    require_spec(file, name, path, err)?;
    fdic_compiler::pipeline::run(src, file, name, run).map_err(|e| {
        match e {
            PipelineError::Diagnostics(ds) => report(path, src, &ds, err),
            PipelineError::Failed(m) => {
                let _ = writeln!(err, "error: {m}");
            }
        }
        MODEL_ERROR
    })
}

/// The specification named on the command line exists in `file` (else the
/// error, with the closest name, and the usage exit code).
pub(crate) fn require_spec(
    file: &fdic_grammar::ast::File,
    name: &str,
    path: &str,
    err: &mut dyn Write,
) -> Result<(), i32> {
    if file.spec(name).is_some() {
        return Ok(());
    }
    let names: Vec<&str> = file.specs.iter().map(|s| s.name.name.as_str()).collect();
    crate::unknown_name(err, "FDI specification", name, path, &names);
    Err(USAGE)
}

/// The model file at `path`, read and parsed (diagnostics written; `Err`
/// carries the exit code).
pub(crate) fn load(
    path: &str,
    err: &mut dyn Write,
) -> Result<(String, fdic_grammar::ast::File), i32> {
    let src = read(path, err).ok_or(USAGE)?;
    let file = fdic_grammar::parse(&src).map_err(|d| {
        report(path, &src, &[d], err);
        MODEL_ERROR
    })?;
    Ok((src, file))
}
