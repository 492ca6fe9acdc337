//! The `fdic` command-line tool: subcommands, file input, output formats and
//! exit codes (0 success, 1 model error, 2 bad usage). This is the only crate
//! that reads files or writes outputs.

pub mod fleet;
pub mod render;

use clap::{Parser, Subcommand, ValueEnum};
use fdic_compiler::lower::{file_diagnostics, instanced_models};
use fdic_compiler::model::{FlatModel, Role};
use fdic_compiler::numerics::DescriptorSystem;
use fdic_grammar::{ast, Diagnostic};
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

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Parse and check a file; summarize each model; list models, FDI specifications and scenarios.
    Check {
        file: String,
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
    /// Linearize a model at an operating point: the descriptor matrices with signal names.
    Linearize {
        file: String,
        /// The model (block) to linearize.
        #[arg(long)]
        model: String,
        /// The operating point or trim to linearize at (default: the first declared, else zero).
        #[arg(long)]
        at: Option<String>,
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
    },
}

/// Exit codes.
pub const OK: i32 = 0;
pub const MODEL_ERROR: i32 = 1;
pub const USAGE: i32 = 2;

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
        Command::Linearize {
            file,
            model,
            at,
            format,
        } => linearize(&file, &model, at.as_deref(), format, out, err),
    }
}

fn read(path: &str, err: &mut dyn Write) -> Option<String> {
    match std::fs::read_to_string(path) {
        Ok(s) => Some(s),
        Err(e) => {
            let _ = writeln!(err, "error: cannot read `{path}`: {e}");
            None
        }
    }
}

fn report(path: &str, src: &str, diags: &[Diagnostic], err: &mut dyn Write) {
    for d in diags {
        let _ = err.write_all(render::render(path, src, d).as_bytes());
    }
}

/// One model's signal summary.
pub fn summary(m: &FlatModel) -> serde_json::Value {
    let by_role: serde_json::Map<String, serde_json::Value> = m
        .inputs_by_role()
        .into_iter()
        .map(|(r, idx)| {
            (
                r.name().to_string(),
                json!(idx
                    .iter()
                    .map(|&i| m.inputs[i].signal.name.clone())
                    .collect::<Vec<_>>()),
            )
        })
        .collect();
    json!({
        "states": m.states.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "algebraic": m.algebraics.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "inputs": by_role,
        "outputs": m.outputs.iter().map(|o| o.signal.name.clone()).collect::<Vec<_>>(),
        "equations": m.equations.len(),
        "time": if m.sample_time.is_some() { "discrete" } else { "continuous" },
        "sample_time": m.sample_time,
        "operating_points": m.operating_points.iter().map(|o| o.name.clone()).chain(m.trims.iter().map(|t| t.name.clone())).collect::<Vec<_>>(),
    })
}

fn check(path: &str, format: Format, out: &mut dyn Write, err: &mut dyn Write) -> i32 {
    let Some(src) = read(path, err) else {
        return USAGE;
    };
    let file = match fdic_grammar::parse(&src) {
        Ok(f) => f,
        Err(d) => {
            report(path, &src, std::slice::from_ref(&d), err);
            if format == Format::Json {
                let _ = writeln!(
                    out,
                    "{}",
                    serde_json::to_string_pretty(
                        &json!({"file": path, "ok": false, "diagnostics": [d]})
                    )
                    .unwrap_or_default()
                );
            }
            return MODEL_ERROR;
        }
    };
    let components = instanced_models(&file);
    let mut diags = file_diagnostics(&file);
    let mut models = Vec::new();
    for b in &file.blocks {
        let users: Vec<String> = file
            .blocks
            .iter()
            .filter(|u| u.stmts.iter().any(|s| matches!(&s.kind, ast::StmtKind::Instance { model, .. } if model.name == b.name.name)))
            .map(|u| u.name.name.clone())
            .collect();
        let is_component = components.contains(&b.name.name);
        let mut entry = json!({
            "name": b.name.name,
            "kind": b.kind.keyword(),
            "doc": b.doc,
            "component": is_component,
            "instanced_by": users,
        });
        if !is_component {
            match fdic_compiler::lower(&file, &b.name.name) {
                Ok(m) => {
                    entry["summary"] = summary(&m);
                    diags.extend(m.warnings.iter().cloned());
                }
                Err(ds) => {
                    // File-level diagnostics are already in the list once.
                    let file_level = file_diagnostics(&file);
                    diags.extend(ds.into_iter().filter(|d| !file_level.contains(d)));
                }
            }
        }
        models.push(entry);
    }
    let mut seen = Vec::new();
    diags.retain(|d| {
        let key = (d.code, d.span, d.message.clone());
        if seen.contains(&key) {
            false
        } else {
            seen.push(key);
            true
        }
    });
    let ok = !diags.iter().any(Diagnostic::is_error);
    report(path, &src, &diags, err);
    match format {
        Format::Json => {
            let v = json!({
                "file": path,
                "ok": ok,
                "models": models,
                "fdi_specifications": [],
                "scenarios": [],
                "diagnostics": diags,
            });
            let _ = writeln!(
                out,
                "{}",
                serde_json::to_string_pretty(&v).unwrap_or_default()
            );
        }
        Format::Text => {
            let _ = writeln!(out, "{path}: {} block(s)", file.blocks.len());
            for m in &models {
                let name = m["name"].as_str().unwrap_or("");
                let kind = m["kind"].as_str().unwrap_or("");
                if m["component"].as_bool() == Some(true) {
                    let users: Vec<&str> = m["instanced_by"]
                        .as_array()
                        .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
                        .unwrap_or_default();
                    let _ = writeln!(
                        out,
                        "  {kind} {name}: component, instanced by {}",
                        users.join(", ")
                    );
                    continue;
                }
                let Some(s) = m.get("summary") else {
                    let _ = writeln!(out, "  {kind} {name}: has errors");
                    continue;
                };
                let len = |k: &str| s[k].as_array().map_or(0, Vec::len);
                let _ = writeln!(
                    out,
                    "  {kind} {name}: {}, {} states, {} algebraic variables, {} equations, {} outputs",
                    s["time"].as_str().unwrap_or(""),
                    len("states"),
                    len("algebraic"),
                    s["equations"],
                    len("outputs")
                );
                for r in Role::ALL {
                    let names: Vec<&str> = s["inputs"][r.name()]
                        .as_array()
                        .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
                        .unwrap_or_default();
                    if !names.is_empty() {
                        let _ = writeln!(
                            out,
                            "    {:<12} {}",
                            format!("{}:", r.name()),
                            names.join(", ")
                        );
                    }
                }
                let outs: Vec<&str> = s["outputs"]
                    .as_array()
                    .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
                    .unwrap_or_default();
                let _ = writeln!(
                    out,
                    "    {:<12} {}",
                    "outputs:",
                    if outs.is_empty() {
                        "(none)".into()
                    } else {
                        outs.join(", ")
                    }
                );
                let ops: Vec<&str> = s["operating_points"]
                    .as_array()
                    .map(|a| a.iter().filter_map(|x| x.as_str()).collect())
                    .unwrap_or_default();
                if !ops.is_empty() {
                    let _ = writeln!(out, "    {:<12} {}", "points:", ops.join(", "));
                }
            }
            let _ = writeln!(out, "fdi specifications: (none)");
            let _ = writeln!(out, "scenarios: (none)");
            let (ne, nw) = (
                diags.iter().filter(|d| d.is_error()).count(),
                diags.iter().filter(|d| !d.is_error()).count(),
            );
            let _ = writeln!(out, "{ne} error(s), {nw} warning(s)");
        }
    }
    if ok {
        OK
    } else {
        MODEL_ERROR
    }
}

fn linearize(
    path: &str,
    model: &str,
    at: Option<&str>,
    format: Format,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let Some(src) = read(path, err) else {
        return USAGE;
    };
    let file = match fdic_grammar::parse(&src) {
        Ok(f) => f,
        Err(d) => {
            report(path, &src, &[d], err);
            return MODEL_ERROR;
        }
    };
    if file.block(model).is_none() {
        let names: Vec<&str> = file.blocks.iter().map(|b| b.name.name.as_str()).collect();
        let _ = writeln!(err, "error: no model named `{model}` in `{path}`");
        match fdic_grammar::did_you_mean(model, names.iter().copied()) {
            Some(s) => {
                let _ = writeln!(err, "  help: did you mean `{s}`?");
            }
            None => {
                let _ = writeln!(err, "  help: the file defines: {}", names.join(", "));
            }
        }
        return USAGE;
    }
    let mut m = match fdic_compiler::lower(&file, model) {
        Ok(m) => m,
        Err(ds) => {
            report(path, &src, &ds, err);
            return MODEL_ERROR;
        }
    };
    report(path, &src, &m.warnings, err);
    let lin = match fdic_compiler::linearize(&mut m, at) {
        Ok(l) => l,
        Err(d) => {
            report(path, &src, &[d], err);
            return MODEL_ERROR;
        }
    };
    match format {
        Format::Json => {
            let v = json!({
                "schema": "fdic.linearization/1",
                "model": lin.model,
                "operating_point": lin.operating_point,
                "rank_E": lin.rank_e,
                "dynamic_states": lin.rank_e,
                "algebraic_variables": m.nz(),
                "system": lin.system,
            });
            let _ = writeln!(
                out,
                "{}",
                serde_json::to_string_pretty(&v).unwrap_or_default()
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

fn matrix_text(name: &str, m: &faer::Mat<f64>, rows: &[String], cols: &[String]) -> String {
    let mut s = format!("{name} ({}x{}):\n", m.nrows(), m.ncols());
    if m.nrows() == 0 || m.ncols() == 0 {
        s.push_str("  (empty)\n");
        return s;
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
