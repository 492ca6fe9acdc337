//! `fdic compile`: a verified filter bank as C99 or Rust sources.
//!
//! The bank comes from a specification (synthesized and verified now) or
//! from a bank file written earlier by `fdic synthesize` (verified again on
//! loading). Nothing is written unless every row has a verified filter; the
//! sources are written all or none (temporary files, then renames).

use crate::front::{bank_of, BankSource};
use crate::output::write_all_or_none;
use crate::{MODEL_ERROR, OK, USAGE};
use fdic_compiler::bank::FilterBank;
use fdic_compiler::codegen::{generate, CodegenOptions, Target};
use std::io::Write;

/// A summary of the bank for people.
pub fn summary(bank: &FilterBank) -> String {
    let mut s = format!(
        "bank `{}` for model `{}` at `{}`: {} residual(s), inputs {}\n",
        bank.name(),
        bank.model(),
        bank.operating_point(),
        bank.residuals().len(),
        bank.inputs()
            .iter()
            .map(|i| match &i.unit {
                Some(u) => format!("{} [{u}]", i.name),
                None => i.name.clone(),
            })
            .collect::<Vec<_>>()
            .join(", ")
    );
    match bank.sample_time() {
        Some(t) => s.push_str(&format!(
            "  sample time {t} s ({})\n",
            bank.discretization()
                .map_or("continuous".into(), |d| d.describe())
        )),
        None => s.push_str("  continuous time\n"),
    }
    for r in bank.residuals() {
        let sig: Vec<&str> = bank
            .faults()
            .iter()
            .zip(&r.signature)
            .filter(|(_, &on)| on)
            .map(|(f, _)| f.as_str())
            .collect();
        s.push_str(&format!(
            "  {}: order {}, sees {}, threshold {}",
            r.name,
            r.filter.order(),
            if sig.is_empty() {
                "no fault".to_string()
            } else {
                sig.join(", ")
            },
            r.threshold
        ));
        if let Some(e) = &r.discretization_error {
            s.push_str(&format!(
                "; below {:.4} rad/s (a tenth of Nyquist) the discrete filter is within {:.2e} of the continuous one (bound {:.2e}), DC within {:.1e}; on the sampled plant it leaks {:.2e} per unit known input or disturbance against {:.2e} per unit of its weakest fault",
                e.band, e.measured, e.bound, e.dc, e.sampled_leak, e.sampled_fault_gain
            ));
        }
        s.push('\n');
    }
    let ev = bank.evaluation();
    s.push_str(&format!(
        "  evaluation: re <- {}*re + |r|, theta = {}*|r| + {}*re, fire after {} sample(s) with theta >= threshold{}{}\n",
        ev.gamma,
        ev.alpha,
        ev.beta,
        ev.persistence,
        if ev.release < 1.0 {
            format!(", stay fired while theta >= {} * threshold", ev.release)
        } else {
            String::new()
        },
        if ev.latch {
            "; the first isolated fault is latched until reset"
        } else {
            ""
        }
    ));
    s
}

/// `fdic compile`.
pub fn compile(
    source: BankSource<'_>,
    target: Target,
    outdir: &str,
    float: bool,
    units: crate::Units,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let bank = match bank_of(&source, err) {
        Ok(b) if units == crate::Units::Si => b.with_si_inputs(),
        Ok(b) => b,
        Err(c) => return c,
    };
    let files = match generate(
        &bank,
        target,
        CodegenOptions {
            float,
            si_inputs: units == crate::Units::Si,
        },
    ) {
        Ok(f) => f,
        Err(e) => {
            let _ = writeln!(err, "error: {e}");
            return MODEL_ERROR;
        }
    };
    let dir = std::path::Path::new(outdir);
    if dir.exists() && !dir.is_dir() {
        let _ = writeln!(
            err,
            "error: `{outdir}` is a file, not a folder\n  help: `--out` names the folder the sources are written to (created if missing)"
        );
        return USAGE;
    }
    if let Err(e) = std::fs::create_dir_all(dir) {
        let _ = writeln!(err, "error: cannot create `{outdir}`: {e}");
        return USAGE;
    }
    let paths: Vec<std::path::PathBuf> = files.iter().map(|f| dir.join(&f.name)).collect();
    let pairs: Vec<(&std::path::Path, String)> = paths
        .iter()
        .zip(&files)
        .map(|(p, f)| (p.as_path(), f.text.clone()))
        .collect();
    let input = match source {
        BankSource::Spec { file, .. } => file,
        BankSource::Bank { bank, .. } => bank,
    };
    let mut inputs = vec![std::path::Path::new(input)];
    if let BankSource::Bank { model: Some(m), .. } = source {
        inputs.push(std::path::Path::new(m));
    }
    if let Err(e) = write_all_or_none(&pairs, &inputs) {
        let _ = writeln!(err, "error: {e}");
        return USAGE;
    }
    let _ = write!(out, "{}", summary(&bank));
    let _ = writeln!(
        out,
        "wrote {}",
        paths
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    OK
}
