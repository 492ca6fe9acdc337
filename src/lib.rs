//! The `fdic` command-line tool: subcommands, file input, output formats and
//! exit codes (0 success, 1 model error, 2 bad usage). This is the only crate
//! that reads files or writes outputs.

pub mod analyze;
pub mod compile;
pub mod fleet;
pub mod front;
mod log;
mod output;
pub mod plot;
pub mod prepared;
pub mod render;
pub mod simulate;
pub mod validate;
pub mod validate_page;

use clap::{Args, Parser, Subcommand, ValueEnum};
pub use fdic_compiler::check::{scenario_plan, BlockSummary, InputsByRole, ModelSummary};
use fdic_compiler::model::FlatModel;
use fdic_compiler::numerics::DescriptorSystem;
use fdic_grammar::{Code, Diagnostic};
use serde::Serialize;
use serde_json::json;
use std::io::Write;

#[derive(Parser, Debug)]
#[command(
    name = "fdic",
    version,
    about = "Compiler for fault detection and isolation filters"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Format {
    Text,
    Json,
}

/// Report formats of `fdic analyze`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum ReportFormat {
    Text,
    Markdown,
    Json,
}

/// The units a command's numbers are in: SI, or as declared in the model.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Units {
    /// SI units (the synthesis model's).
    Si,
    /// The units declared in the model (`parameter`, `input`, `output`).
    Declared,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Parse and check a file; summarize each model; list models, FDI specifications and scenarios.
    Check {
        /// The model file (`.ema`; `-` reads standard input).
        file: String,
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Linearize a model at an operating point: the descriptor matrices with signal names.
    Linearize {
        #[command(flatten)]
        at: ModelAt,
        /// JSON matrices as nonzero triplets `{rows, cols, entries: [[i, j, v], ...]}`
        /// (schema `fdic.linearization.sparse/1`), for large sparse models.
        #[arg(long)]
        sparse: bool,
    },
    /// Analyze an FDI specification: achievable signatures, feasibility, the verified filter bank.
    Analyze {
        /// The model file (`.ema`; `-` reads standard input).
        file: String,
        /// The specification (`fdi NAME for MODEL`); default: every one in the file.
        #[arg(long)]
        spec: Option<String>,
        #[arg(long, value_enum, default_value_t = ReportFormat::Text)]
        format: ReportFormat,
        /// Check every requested row's least order with the independent
        /// oracle (polynomial annihilators degree by degree); exit code 3
        /// when it disagrees.
        #[arg(long)]
        certify: bool,
        /// List the achievable signatures of every specification (always
        /// computed for `signature achievable`).
        #[arg(long)]
        achievable: bool,
        /// The units of the DC and peak gains (per unit of each fault).
        #[arg(long, value_enum, default_value_t = Units::Si)]
        units: Units,
    },
    /// Synthesize the filter bank of an FDI specification into files (JSON and an Octave/MATLAB script).
    Synthesize {
        /// The model file (`.ema`; `-` reads standard input).
        file: String,
        /// The specification (`fdi NAME for MODEL`) to synthesize.
        #[arg(long)]
        spec: String,
        /// Output directory.
        #[arg(long, default_value = ".")]
        out: String,
        /// The units the written filters read (`Q` takes y, u) and their
        /// gains are per (`R` per unit of each fault): SI or as declared.
        #[arg(long, value_enum, default_value_t = Units::Si)]
        units: Units,
    },
    /// Structure of the linearized model: poles, zeros, Kronecker indices, minimal order, stability, DC gain.
    Inspect(ModelAt),
    /// Explain an error code (`fdic explain E0301`), or list every code.
    Explain {
        /// The code, e.g. `E0301`; without one, the list of codes.
        code: Option<String>,
    },
    /// Simulate a scenario: the nonlinear model with its inputs and fault injections, the bank in the loop.
    Simulate {
        /// The model file (`.ema`; `-` reads standard input).
        file: String,
        /// The scenario (`scenario NAME for MODEL`) to run.
        #[arg(long)]
        scenario: String,
        /// Write the trajectories, the bank's sampled inputs, residuals and decisions as CSV.
        #[arg(long)]
        csv: Option<String>,
        /// Plot inputs, outputs and residuals with thresholds and fault onsets (SVG).
        #[arg(long)]
        plot: Option<String>,
        /// Run for this many seconds instead of the scenario's duration.
        #[arg(long)]
        duration: Option<f64>,
        /// Step over the switching events instead of locating them (as `events = 0`).
        #[arg(long)]
        no_events: bool,
    },
    /// Run the bank of a specification on recorded signals (a CSV log with a column per bank input).
    Replay {
        /// The model file (`.ema`; `-` reads standard input).
        file: String,
        /// The specification whose (discrete) bank runs on the log.
        #[arg(long)]
        spec: String,
        /// The log: a header `t [s],NAME [unit],...` and one row per sample.
        #[arg(long)]
        csv: String,
        /// Write the residuals, evaluations and decisions as CSV.
        #[arg(long)]
        out: Option<String>,
        /// Plot the residuals with their thresholds (SVG).
        #[arg(long)]
        plot: Option<String>,
    },
    /// Validate the bank of a specification on the scenarios that monitor it: thresholds from the fault-free runs, detection and isolation per fault, Monte Carlo.
    Validate {
        /// The model file (`.ema`; `-` reads standard input).
        file: String,
        /// The specification whose bank the monitoring scenarios run.
        #[arg(long)]
        spec: String,
        /// Runs per scenario: the nominal one, then parameters drawn in the scenario's `uncertain` ranges (and fresh noise).
        #[arg(long, default_value_t = 1)]
        runs: usize,
        /// Thresholds are this times the largest fault-free evaluation θ.
        #[arg(long, default_value_t = fdic_runtime::validate::DEFAULT_MARGIN)]
        margin: f64,
        /// Run every scenario for this many seconds instead of its duration.
        #[arg(long)]
        duration: Option<f64>,
        /// Write the thresholds into the specification's `threshold` statement in FILE.
        #[arg(long)]
        write_thresholds: bool,
        /// Also write the report as one self-contained HTML page (tables and
        /// the nominal runs' plots inline).
        #[arg(long)]
        html: Option<String>,
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Generate C99 or Rust sources of a verified filter bank (state update, evaluation, decision logic).
    Compile {
        /// The model file: with `--spec`, the bank's source; with `--bank`, the
        /// file the bank was made from, against which its inputs (units, SI
        /// scales, operating-point offsets) are checked.
        file: Option<String>,
        /// The specification to synthesize and compile.
        #[arg(long)]
        spec: Option<String>,
        /// A bank file written by `fdic synthesize` (`<spec>.bank.json`), verified again on loading.
        #[arg(long, conflicts_with_all = ["spec"])]
        bank: Option<String>,
        /// The language of the sources: C99 (`.h`, `.c`) or a Rust module.
        #[arg(long, value_enum)]
        target: TargetArg,
        /// Output directory (created if missing).
        #[arg(long)]
        out: String,
        /// Single precision (Rust: `Real = f32`; C selects it with `<PREFIX>_USE_FLOAT`).
        #[arg(long)]
        float: bool,
        /// The units the generated step function reads its inputs in: as
        /// declared in the model (the default), or SI.
        #[arg(long, value_enum, default_value_t = Units::Declared)]
        units: Units,
    },
}

/// `fdic compile --target`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TargetArg {
    C,
    Rust,
}

/// A model of a file, linearized at a point (the arguments of `linearize` and `inspect`).
#[derive(Args, Debug)]
pub struct ModelAt {
    pub file: String,
    /// The model (block).
    #[arg(long)]
    pub model: String,
    /// The operating point or trim to linearize at (default: the first declared, else zero).
    #[arg(long)]
    pub at: Option<String>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// Exit codes.
pub const OK: i32 = 0;
pub const MODEL_ERROR: i32 = 1;
pub const USAGE: i32 = 2;
/// The output could not be written (the same code as a usage error: the
/// convention is 0 success, 1 a model or FDI failure, 2 usage or I/O).
pub const IO_ERROR: i32 = 2;

/// Run the tool with the given arguments (without the program name handling of clap's exit).
pub fn run(args: &[String], out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { USAGE } else { OK };
            let _ = if e.use_stderr() {
                write!(err, "{e}")
            } else {
                write!(out, "{e}")
            };
            return code;
        }
    };
    match cli.command {
        Command::Check { file, format } => check(&file, format, out, err),
        Command::Linearize { at: a, sparse } => linearize(
            &a.file,
            &a.model,
            a.at.as_deref(),
            a.format,
            sparse,
            out,
            err,
        ),
        Command::Inspect(a) => inspect(&a.file, &a.model, a.at.as_deref(), a.format, out, err),
        Command::Analyze {
            file,
            spec,
            format,
            certify,
            achievable,
            units,
        } => {
            let (f, md) = match format {
                ReportFormat::Text => (Format::Text, false),
                ReportFormat::Markdown => (Format::Text, true),
                ReportFormat::Json => (Format::Json, false),
            };
            analyze::analyze(
                &file,
                spec.as_deref(),
                analyze::Rendering {
                    format: f,
                    markdown: md,
                    units,
                },
                analyze::AnalyzeOptions {
                    certify,
                    achievable,
                },
                out,
                err,
            )
        }
        Command::Synthesize {
            file,
            spec,
            out: dir,
            units,
        } => analyze::synthesize(&file, &spec, &dir, units, out, err),
        Command::Explain { code } => explain(code.as_deref(), out, err),
        Command::Simulate {
            file,
            scenario,
            csv,
            plot,
            duration,
            no_events,
        } => simulate::simulate_cmd(
            &file,
            &scenario,
            simulate::SimulateOptions {
                duration,
                no_events,
                csv: csv.as_deref(),
                plot: plot.as_deref(),
            },
            out,
            err,
        ),
        Command::Validate {
            file,
            spec,
            runs,
            margin,
            duration,
            write_thresholds,
            html,
            format,
        } => validate::validate_cmd(
            &file,
            &spec,
            runs,
            margin,
            duration,
            write_thresholds,
            html.as_deref(),
            format,
            out,
            err,
        ),
        Command::Replay {
            file,
            spec,
            csv,
            out: dest,
            plot,
        } => simulate::replay_cmd(
            &file,
            &spec,
            &csv,
            dest.as_deref(),
            plot.as_deref(),
            out,
            err,
        ),
        Command::Compile {
            file,
            spec,
            bank,
            target,
            out: dir,
            float,
            units,
        } => {
            let source = match (&file, &spec, &bank) {
                (f, _, Some(b)) => front::BankSource::Bank {
                    bank: b,
                    model: f.as_deref(),
                },
                (Some(f), Some(s), None) => front::BankSource::Spec { file: f, spec: s },
                _ => {
                    let _ = writeln!(
                        err,
                        "error: `fdic compile` needs a model file and `--spec NAME`, or `--bank FILE`\n  help: fdic compile models/ema.ema --spec NAME --target c --out DIR"
                    );
                    return USAGE;
                }
            };
            let target = match target {
                TargetArg::C => fdic_compiler::codegen::Target::C,
                TargetArg::Rust => fdic_compiler::codegen::Target::Rust,
            };
            compile::compile(source, target, &dir, float, units, out, err)
        }
    }
}

/// The largest input file read (64 MiB): a larger input (or an endless one,
/// `/dev/zero`) is refused, not read until memory runs out.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// What an input file is, for messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum InputKind {
    Model,
    Bank,
    Log,
}

/// A model file (or `-`, standard input), as text.
pub(crate) fn read(path: &str, err: &mut dyn Write) -> Option<String> {
    read_input(path, InputKind::Model, err)
}

/// An input file of a kind, as text, within [`MAX_INPUT_BYTES`].
pub(crate) fn read_input(path: &str, kind: InputKind, err: &mut dyn Write) -> Option<String> {
    use std::io::Read;
    let mut bytes = Vec::new();
    // `-` is standard input.
    let read = if path == "-" {
        std::io::stdin()
            .lock()
            .take(MAX_INPUT_BYTES + 1)
            .read_to_end(&mut bytes)
    } else {
        std::fs::File::open(path).and_then(|f| f.take(MAX_INPUT_BYTES + 1).read_to_end(&mut bytes))
    };
    if let Err(e) = read {
        let _ = writeln!(err, "error: cannot read `{path}`: {e}");
        return None;
    }
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        let (what, hint) = match kind {
            InputKind::Model => ("a model file", "split a generated model, or check the path"),
            InputKind::Bank => ("a bank file", "a bank file is the `<spec>.bank.json` that `fdic synthesize` writes; check the path"),
            InputKind::Log => ("a CSV log", "replay a shorter stretch of the recording (split the log), or check the path"),
        };
        let _ = writeln!(
            err,
            "error: `{path}` is larger than {} MiB, the limit for {what}\n  help: {hint}",
            MAX_INPUT_BYTES >> 20
        );
        return None;
    }
    // A byte-order mark (some editors write one) is not part of the text.
    let body = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(&bytes);
    match String::from_utf8(body.to_vec()) {
        Ok(s) => Some(s),
        Err(e) => {
            let _ = writeln!(
                err,
                "error: `{path}` is not UTF-8 text (invalid byte at offset {})\n  help: save the file as UTF-8",
                e.utf8_error().valid_up_to()
            );
            None
        }
    }
}

/// The most diagnostics rendered for one file; the rest are counted.
pub const MAX_DIAGNOSTICS_SHOWN: usize = 100;

pub(crate) fn report(path: &str, src: &str, diags: &[Diagnostic], err: &mut dyn Write) {
    for d in diags.iter().take(MAX_DIAGNOSTICS_SHOWN) {
        let _ = err.write_all(render::render(path, src, d).as_bytes());
    }
    if diags.len() > MAX_DIAGNOSTICS_SHOWN {
        let _ = writeln!(
            err,
            "... and {} more diagnostic(s) in `{path}` (the first {MAX_DIAGNOSTICS_SHOWN} are shown)",
            diags.len() - MAX_DIAGNOSTICS_SHOWN
        );
    }
}

/// A model's summary as `fdic check` writes it.
fn write_summary_text(summary: &ModelSummary, out: &mut dyn Write) -> std::io::Result<()> {
    let i = &summary.inputs;
    let rows = [
        ("control:", &i.control),
        ("disturbance:", &i.disturbance),
        ("fault:", &i.fault),
        ("noise:", &i.noise),
        ("aux:", &i.aux),
    ];
    for (label, names) in rows.into_iter().filter(|(_, n)| !n.is_empty()) {
        writeln!(out, "    {label:<12} {}", names.join(", "))?;
    }
    let outs = if summary.outputs.is_empty() {
        "(none)".to_string()
    } else {
        summary.outputs.join(", ")
    };
    writeln!(out, "    {:<12} {outs}", "outputs:")?;
    if !summary.operating_points.is_empty() {
        writeln!(
            out,
            "    {:<12} {}",
            "points:",
            summary.operating_points.join(", ")
        )?;
    }
    Ok(())
}

/// `fdic check`: the session's check of the whole file, rendered.
fn check(path: &str, format: Format, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let Some(src) = read(path, err) else {
        return USAGE;
    };
    let mut session = fdic_compiler::session::Session::new();
    let id = session.add_source(path, &src);
    let checked = session
        .check(id)
        .map(|c| c.as_ref().clone())
        .unwrap_or_else(Err);
    let rep = match checked {
        Ok(r) => r,
        Err(e) => {
            let ds = match e {
                fdic_compiler::session::SessionError::Diagnostics(ds) => ds,
                fdic_compiler::session::SessionError::Failed(m) => {
                    let _ = writeln!(err, "error: {m}");
                    return MODEL_ERROR;
                }
            };
            report(path, &src, &ds, err);
            if format == Format::Json {
                let v = json!({"file": path, "ok": false, "diagnostics": ds});
                print_json(out, &v);
            }
            return MODEL_ERROR;
        }
    };
    let diags = rep.diagnostics;
    let blocks = rep.blocks;
    let specs: Vec<serde_json::Value> = rep
        .specs
        .iter()
        .map(|x| json!({ "name": x.name, "model": x.model, "doc": x.doc }))
        .collect();
    let scenarios: Vec<serde_json::Value> = rep
        .scenarios
        .iter()
        .map(|x| json!({ "name": x.name, "model": x.model, "doc": x.doc }))
        .collect();
    let model_sets: Vec<serde_json::Value> = rep
        .model_sets
        .iter()
        .map(|x| json!({ "name": x.name, "model": x.model, "doc": x.doc, "members": x.members }))
        .collect();
    let ok = !diags.iter().any(Diagnostic::is_error);
    report(path, &src, &diags, err);
    match format {
        Format::Json => {
            let v = json!({
                "file": path,
                "ok": ok,
                "models": blocks,
                "fdi_specifications": specs,
                "scenarios": scenarios,
                "model_sets": model_sets,
                "diagnostics": diags,
            });
            print_json(out, &v);
        }
        Format::Text => {
            let names: Vec<String> = rep
                .specs
                .iter()
                .map(|s| format!("{} (for {})", s.name, s.model))
                .collect();
            let scenario_names: Vec<String> = rep
                .scenarios
                .iter()
                .map(|s| format!("{} (for {})", s.name, s.model))
                .collect();
            let set_names: Vec<String> = rep
                .model_sets
                .iter()
                .map(|s| format!("{} (for {})", s.name, s.model))
                .collect();
            let _ = write_check_text(
                out,
                path,
                &blocks,
                &[&names, &scenario_names, &set_names],
                &diags,
            );
        }
    }
    if ok {
        OK
    } else {
        MODEL_ERROR
    }
}

fn write_check_text(
    out: &mut dyn Write,
    path: &str,
    blocks: &[BlockSummary],
    lists: &[&[String]; 3],
    diags: &[Diagnostic],
) -> std::io::Result<()> {
    let [specs, scenarios, sets] = *lists;
    writeln!(out, "{path}: {} block(s)", blocks.len())?;
    for b in blocks {
        let (kind, name) = (b.kind, &b.name);
        if b.component {
            writeln!(
                out,
                "  {kind} {name}: component, instanced by {}",
                b.instanced_by.join(", ")
            )?;
            continue;
        }
        let Some(s) = &b.summary else {
            writeln!(out, "  {kind} {name}: has errors")?;
            continue;
        };
        writeln!(
            out,
            "  {kind} {name}: {}, {} states, {} algebraic variables, {} equations, {} outputs",
            s.time,
            s.states.len(),
            s.algebraic.len(),
            s.equations,
            s.outputs.len()
        )?;
        write_summary_text(s, out)?;
    }
    if specs.is_empty() {
        writeln!(out, "fdi specifications: (none)")?;
    } else {
        writeln!(out, "fdi specifications: {}", specs.join(", "))?;
    }
    if scenarios.is_empty() {
        writeln!(out, "scenarios: (none)")?;
    } else {
        writeln!(out, "scenarios: {}", scenarios.join(", "))?;
    }
    if !sets.is_empty() {
        writeln!(out, "model sets: {}", sets.join(", "))?;
    }
    let ne = diags.iter().filter(|d| d.is_error()).count();
    writeln!(out, "{ne} error(s), {} warning(s)", diags.len() - ne)
}

/// "error: no WHAT named `name` in `path`" for a name given on the command
/// line, with the closest name or the names the file defines.
pub(crate) fn unknown_name(
    err: &mut dyn Write,
    what: &str,
    name: &str,
    path: &str,
    names: &[&str],
) {
    let _ = writeln!(err, "error: no {what} named `{name}` in `{path}`");
    match fdic_grammar::did_you_mean(name, names.iter().copied()) {
        Some(c) => {
            let _ = writeln!(err, "  help: did you mean `{c}`?");
        }
        None if names.is_empty() => {
            let _ = writeln!(err, "  help: the file defines no {what}");
        }
        None => {
            let _ = writeln!(err, "  help: the file defines: {}", names.join(", "));
        }
    }
}

/// Read, parse, lower and linearize `model` of `path`; diagnostics go to `err`.
/// `Err` carries the exit code.
fn load_linearization(
    path: &str,
    model: &str,
    at: Option<&str>,
    err: &mut dyn Write,
) -> Result<(fdic_compiler::Linearization, FlatModel), i32> {
    let front = front::Front::load(path, err)?;
    let file = front.file();
    if file.block(model).is_none() {
        let names: Vec<&str> = file.blocks.iter().map(|b| b.name.name.as_str()).collect();
        unknown_name(err, "model", model, path, &names);
        return Err(USAGE);
    }
    let mut m = front.lowered(model, err)?;
    report(path, front.src(), &m.warnings, err);
    match fdic_compiler::linearize(&mut m, at) {
        Ok(l) => Ok((l, m)),
        Err(d) => {
            report(path, front.src(), &[d], err);
            Err(MODEL_ERROR)
        }
    }
}

fn linearize(
    path: &str,
    model: &str,
    at: Option<&str>,
    format: Format,
    sparse: bool,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let (lin, m) = match load_linearization(path, model, at, err) {
        Ok(x) => x,
        Err(code) => return code,
    };
    match format {
        Format::Json => {
            use fdic_compiler::numerics::descriptor::{MatrixLayout, SystemJson};
            // Serialized straight from the system (a `json!` value tree of
            // a 3,000-state model's matrices took most of a gigabyte).
            #[derive(Serialize)]
            struct Out<'a> {
                algebraic_variables: usize,
                dynamic_states: usize,
                model: &'a str,
                operating_point: &'a fdic_compiler::linearize::SolvedPoint,
                #[serde(rename = "rank_E")]
                rank_e: usize,
                schema: &'static str,
                system: SystemJson<'a>,
            }
            let (schema, layout) = if sparse {
                ("fdic.linearization.sparse/1", MatrixLayout::Sparse)
            } else {
                ("fdic.linearization/1", MatrixLayout::Dense)
            };
            print_json(
                out,
                &Out {
                    schema,
                    model: &lin.model,
                    operating_point: &lin.operating_point,
                    rank_e: lin.rank_e,
                    dynamic_states: lin.rank_e,
                    algebraic_variables: m.nz(),
                    system: SystemJson {
                        system: &lin.system,
                        layout,
                    },
                },
            );
        }
        Format::Text => {
            let _ = write!(out, "{}", render_linearization(&lin, &m));
        }
    }
    OK
}

fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&x.abs()) {
        let s = format!("{x:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{x:.5e}")
    }
}

/// Matrices with more entries than this are listed by their nonzeros
/// when fewer than a tenth are nonzero.
pub const SPARSE_TEXT_ENTRIES: usize = 10_000;

fn matrix_text(name: &str, m: &faer::Mat<f64>, rows: &[String], cols: &[String]) -> String {
    let mut s = format!("{name} ({}x{}):\n", m.nrows(), m.ncols());
    if m.nrows() == 0 || m.ncols() == 0 {
        s.push_str("  (empty)\n");
        return s;
    }
    let entries = m.nrows() * m.ncols();
    if entries > SPARSE_TEXT_ENTRIES {
        let nonzeros = (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
            .filter(|&(i, j)| m[(i, j)] != 0.0)
            .count();
        if nonzeros * 10 < entries {
            // A large sparse matrix: its nonzeros by row (a dense table
            // of a 3,000-state model would be 9 million cells).
            s = format!(
                "{name} ({}x{}, {nonzeros} nonzero entries, by row):\n",
                m.nrows(),
                m.ncols()
            );
            for i in 0..m.nrows() {
                let row: Vec<String> = (0..m.ncols())
                    .filter(|&j| m[(i, j)] != 0.0)
                    .map(|j| format!("{} {}", cols[j], fmt_num(m[(i, j)])))
                    .collect();
                if !row.is_empty() {
                    s.push_str(&format!("  {}: {}\n", rows[i], row.join(", ")));
                }
            }
            return s;
        }
    }
    let cells: Vec<Vec<String>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| fmt_num(m[(i, j)])).collect())
        .collect();
    let rw = rows.iter().map(String::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..m.ncols())
        .map(|j| {
            cells
                .iter()
                .map(|r| r[j].len())
                .max()
                .unwrap_or(1)
                .max(cols[j].len())
        })
        .collect();
    s.push_str(&format!("  {:rw$}", ""));
    for (j, c) in cols.iter().enumerate() {
        s.push_str(&format!("  {:>w$}", c, w = widths[j]));
    }
    s.push('\n');
    for (i, r) in cells.iter().enumerate() {
        s.push_str(&format!("  {:rw$}", rows[i]));
        for (j, c) in r.iter().enumerate() {
            s.push_str(&format!("  {:>w$}", c, w = widths[j]));
        }
        s.push('\n');
    }
    s
}

/// The text rendering of a linearization.
pub fn render_linearization(lin: &fdic_compiler::Linearization, m: &FlatModel) -> String {
    let sys: &DescriptorSystem = &lin.system;
    let time = match sys.ts {
        Some(t) => format!("discrete, Ts = {t} s"),
        None => "continuous".into(),
    };
    let op = &lin.operating_point;
    let eq = if op.max_derivative == 0.0 {
        "equilibrium".to_string()
    } else {
        format!("not an equilibrium: max |der| = {:.3e}", op.max_derivative)
    };
    let mut s = format!(
        "model {} ({time}), linearized at `{}` ({eq})\n",
        lin.model, op.name
    );
    s.push_str(&format!(
        "descriptor states: {} ({} dynamic = rank E, {} algebraic)\n",
        sys.order(),
        lin.rank_e,
        m.nz()
    ));
    for (g, r) in sys.groups.ranges() {
        if !r.is_empty() {
            s.push_str(&format!("  {g:<13} {}\n", sys.input_names[r].join(", ")));
        }
    }
    s.push_str(&format!(
        "  {:<13} {}\n",
        "outputs",
        sys.output_names.join(", ")
    ));
    s.push_str("E x' = A x + B u,  y = C x + D u\n");
    let eqs: Vec<String> = (1..=sys.a.nrows()).map(|i| format!("eq{i}")).collect();
    let e = sys.e_matrix();
    s.push_str(&matrix_text("E", &e, &eqs, &sys.state_names));
    s.push_str(&matrix_text("A", &sys.a, &eqs, &sys.state_names));
    s.push_str(&matrix_text("B", &sys.b, &eqs, &sys.input_names));
    s.push_str(&matrix_text(
        "C",
        &sys.c,
        &sys.output_names,
        &sys.state_names,
    ));
    s.push_str(&matrix_text(
        "D",
        &sys.d,
        &sys.output_names,
        &sys.input_names,
    ));
    s
}

fn inspect(
    path: &str,
    model: &str,
    at: Option<&str>,
    format: Format,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let (lin, _) = match load_linearization(path, model, at, err) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let tol = fdic_compiler::numerics::Tolerances::default();
    let ins = match fdic_compiler::numerics::inspect::inspect(&lin.system, &tol) {
        Ok(i) => i,
        Err(e) => {
            let _ = writeln!(err, "error: cannot inspect `{model}`: {e}");
            return MODEL_ERROR;
        }
    };
    match format {
        Format::Json => {
            let v = json!({
                "schema": "fdic.inspection/1",
                "model": lin.model,
                "operating_point": lin.operating_point.name,
                "tolerances": tol,
                "inputs": lin.system.input_names,
                "outputs": lin.system.output_names,
                "inspection": ins,
            });
            print_json(out, &v);
        }
        Format::Text => {
            let _ = write!(out, "{}", render_inspection(&lin, &ins, &tol));
        }
    }
    OK
}

fn fmt_c(z: &fdic_compiler::numerics::complex::C64) -> String {
    if z.im == 0.0 {
        fmt_num(z.re)
    } else {
        format!(
            "{} {} {}i",
            fmt_num(z.re),
            if z.im < 0.0 { "-" } else { "+" },
            fmt_num(z.im.abs())
        )
    }
}

fn list_c(v: &[fdic_compiler::numerics::complex::C64]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.iter().map(fmt_c).collect::<Vec<_>>().join(", ")
    }
}

fn list_u(v: &[usize]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The text rendering of `fdic inspect`.
pub fn render_inspection(
    lin: &fdic_compiler::Linearization,
    ins: &fdic_compiler::numerics::inspect::Inspection,
    tol: &fdic_compiler::numerics::Tolerances,
) -> String {
    let sys = &lin.system;
    let var = if ins.discrete { "z" } else { "s" };
    let mut s = format!(
        "model {} linearized at `{}`: {} states (rank E = {}), {} inputs, {} outputs, {}\n",
        lin.model,
        lin.operating_point.name,
        ins.order,
        ins.rank_e,
        ins.inputs,
        ins.outputs,
        match ins.sample_time {
            Some(t) => format!("discrete (Ts = {t} s)"),
            None => "continuous".into(),
        }
    );
    s.push_str(&format!("tolerances: {tol}\n"));
    s.push_str(&format!("normal rank of G({var}): {}\n", ins.normal_rank));
    s.push_str(&format!(
        "finite poles ({}): {}\n",
        ins.finite_poles.len(),
        list_c(&ins.finite_poles)
    ));
    s.push_str(&format!(
        "infinite poles: {} (non-dynamic modes: {})\n",
        ins.infinite_poles, ins.nondynamic_modes
    ));
    s.push_str(&format!(
        "finite zeros ({}): {}\n",
        ins.finite_zeros.len(),
        list_c(&ins.finite_zeros)
    ));
    let inf: Vec<String> = ins
        .infinite_zeros
        .iter()
        .enumerate()
        .filter(|(_, &k)| k > 0)
        .map(|(i, k)| format!("{k} of degree {}", i + 1))
        .collect();
    s.push_str(&format!(
        "infinite zeros: {}\n",
        if inf.is_empty() {
            "none".to_string()
        } else {
            inf.join(", ")
        }
    ));
    s.push_str(&format!(
        "Kronecker indices: right {}, left {}\n",
        list_u(&ins.right_kronecker_indices),
        list_u(&ins.left_kronecker_indices)
    ));
    s.push_str(&format!(
        "minimal order: {} ({}; irreducible order {})\n",
        ins.minimal_order,
        if ins.proper { "proper" } else { "improper" },
        ins.irreducible_order
    ));
    let st = &ins.stability;
    let bound = if ins.discrete { "max |z|" } else { "max Re s" };
    s.push_str(&format!(
        "stability: {}{}\n",
        if st.stable {
            "stable".to_string()
        } else {
            format!(
                "unstable ({} pole{} on or beyond the boundary)",
                st.unstable_poles,
                if st.unstable_poles == 1 { "" } else { "s" }
            )
        },
        st.abscissa
            .map_or(String::new(), |a| format!(", {bound} = {}", fmt_num(a)))
    ));
    let g = &ins.dc_gain;
    let m = faer::Mat::from_fn(g.len(), g.first().map_or(0, |r| r.len()), |i, j| g[i][j]);
    let _ = var;
    s.push_str(&matrix_text(
        "DC gain",
        &m,
        &sys.output_names,
        &sys.input_names,
    ));
    s
}

/// Write `v` as pretty JSON and a newline (the `--format json` output of every command).
/// Write `v` as pretty JSON, streamed (a large model's matrices are not
/// built into one string first).
pub(crate) fn print_json(out: &mut dyn Write, v: &impl serde::Serialize) {
    let mut w = std::io::BufWriter::with_capacity(1 << 16, out);
    if serde_json::to_writer_pretty(&mut w, v).is_ok() {
        let _ = writeln!(w);
    }
    let _ = w.flush();
}

/// `fdic explain [CODE]`.
fn explain(code: Option<&str>, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    use fdic_grammar::explain::{explain, Reported};
    let Some(text) = code else {
        for c in Code::ALL {
            let _ = writeln!(out, "{}  {}", c.as_str(), explain(c).title);
        }
        return OK;
    };
    let Some(c) = Code::parse(text) else {
        let all: Vec<&str> = Code::ALL.iter().map(|c| c.as_str()).collect();
        let _ = writeln!(
            err,
            "error: `{text}` is not an fdic error code\n  help: codes are {} to {}; `fdic explain` lists them ({} codes)",
            all.first().copied().unwrap_or("E0001"),
            all.iter().max().copied().unwrap_or("E0001"),
            all.len()
        );
        return USAGE;
    };
    let e = explain(c);
    let command = match e.reported {
        Reported::Check => "fdic check example.ema".to_string(),
        Reported::Linearize(m, None) => format!("fdic linearize example.ema --model {m}"),
        Reported::Linearize(m, Some(at)) => {
            format!("fdic linearize example.ema --model {m} --at {at}")
        }
        Reported::Analyze(s) => format!("fdic analyze example.ema --spec {s}"),
    };
    let example: String = e.example.lines().map(|l| format!("    {l}\n")).collect();
    let _ = write!(
        out,
        "{}: {}\n\n{}\n\nExample (`{command}` reports it):\n\n{example}\nFix: {}\n",
        c.as_str(),
        e.title,
        e.meaning,
        e.fix
    );
    OK
}
