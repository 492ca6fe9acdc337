//! A scenario ready to run (`fdic simulate`, `fdic validate`, the Python
//! package): its plan and model lowered, the model compiled, the starting
//! point solved, recorded inputs read, and the monitoring bank from the
//! compiler session.

use crate::{report, MODEL_ERROR};
use fdic_compiler::bank::FilterBank;
use fdic_compiler::model::FlatModel;
use fdic_compiler::scenario::ScenarioPlan;
use fdic_compiler::session::{answer, Session, SourceId};
use fdic_runtime::compiled::CompiledModel;
use fdic_runtime::simulate::{self, Run};
use std::io::Write;

/// A scenario ready to run: the plan, its model lowered and compiled, the
/// starting point, the monitoring bank.
pub struct Prepared {
    pub plan: ScenarioPlan,
    pub model: FlatModel,
    pub compiled: CompiledModel,
    pub start: fdic_compiler::model::Point,
    pub bank: Option<FilterBank>,
}

/// Resolve, lower, compile and (with a monitor) synthesize scenario
/// `scenario` of the session's source `id`: the monitoring bank is the
/// session's (one synthesis per specification, however many scenarios it
/// monitors). Errors are written; the exit code is returned.
pub fn prepare(
    s: &Session,
    id: SourceId,
    scenario: &str,
    err: &mut dyn Write,
) -> Result<Prepared, i32> {
    let path = s.name(id).unwrap_or_default();
    let src: std::sync::Arc<str> = s.text(id).unwrap_or_else(|_| "".into());
    let planned = s
        .scenario(id, scenario)
        .map_err(|e| crate::front::render(&path, &src, &e, err))?;
    let (mut plan, mut model) = answer(&planned)
        .cloned()
        .map_err(|e| crate::front::render(&path, &src, &e, err))?;
    resolve_recorded(&path, &src, &mut plan, &model, err)?;
    let compiled = CompiledModel::new(&model).map_err(|e| {
        let _ = writeln!(err, "error: scenario `{scenario}`: {e}");
        MODEL_ERROR
    })?;
    let start = simulate::starting_point(&mut model, &plan).map_err(|e| {
        let _ = writeln!(err, "error: scenario `{scenario}`: {e}");
        MODEL_ERROR
    })?;
    let bank = match &plan.monitor {
        None => None,
        Some(spec) => {
            let bank = crate::front::bank_in(s, id, spec, err)?;
            if bank.sample_time().is_none() {
                let _ = writeln!(
                    err,
                    "error: scenario `{scenario}` is monitored by `{spec}`, a continuous bank\n  help: add `sample_time 1 [ms];` (and `discretize zoh;`) to the specification: the bank in the loop is the discrete one the generated code runs"
                );
                return Err(MODEL_ERROR);
            }
            Some(bank)
        }
    };
    Ok(Prepared {
        plan,
        model,
        compiled,
        start,
        bank,
    })
}

/// Read the logs of the scenario's `recorded(...)` inputs (paths relative
/// to the model file) into its inputs.
fn resolve_recorded(
    path: &str,
    src: &str,
    plan: &mut fdic_compiler::scenario::ScenarioPlan,
    model: &fdic_compiler::model::FlatModel,
    err: &mut dyn Write,
) -> Result<(), i32> {
    let dir = if path == "-" {
        std::path::PathBuf::from(".")
    } else {
        std::path::Path::new(path)
            .parent()
            .map_or_else(|| std::path::PathBuf::from("."), |p| p.to_path_buf())
    };
    for k in 0..plan.recorded.len() {
        let rec = plan.recorded[k].clone();
        let file = dir.join(&rec.file);
        let shown = file.display().to_string();
        let fail = |msg: String, err: &mut dyn Write| {
            let d = fdic_grammar::Diagnostic::error(
                fdic_grammar::Code::BadScenario,
                rec.span,
                format!("input `{}` from `{}`: {msg}", rec.input, rec.file),
            )
            .hint("a CSV log: a header `t [s],NAME [unit],...` and one row per sample (as `fdic simulate --csv` writes)");
            report(path, src, &[d], err);
            MODEL_ERROR
        };
        let mut sink = Vec::new();
        let Some(text) = crate::read_input(&shown, crate::InputKind::Log, &mut sink) else {
            return Err(fail(
                String::from_utf8_lossy(&sink)
                    .trim()
                    .trim_start_matches("error: ")
                    .to_string(),
                err,
            ));
        };
        let dim = model.inputs[rec.index].signal.dim;
        let (t, v) = crate::log::read_csv(&shown, &text)
            .and_then(|log| crate::log::signal_si(&log, &shown, &rec.column, dim))
            .map_err(|m| fail(m, err))?;
        plan.resolve_recorded(k, t, v).map_err(|m| fail(m, err))?;
    }
    plan.recorded.clear();
    Ok(())
}

impl Prepared {
    /// Shorten (or lengthen) the run: a quick look at a long scenario.
    pub fn set_duration(&mut self, duration: f64) -> Result<(), String> {
        if let Some(until) = self.plan.recorded_until.filter(|&u| duration > u) {
            return Err(format!(
                "a recorded input's log ends at {} s",
                fdic_compiler::pipeline::fmt_num(until)
            ));
        }
        self.plan.duration = duration;
        self.plan.breakpoints.retain(|&t| t < duration);
        self.plan.add_switching_breakpoints().map_err(|(_, m)| m)
    }

    pub fn run(&self, seed: u64) -> Result<Run, String> {
        simulate::run(
            &self.model,
            &self.compiled,
            &self.plan,
            &self.start,
            self.bank.as_ref(),
            seed,
        )
    }
}
