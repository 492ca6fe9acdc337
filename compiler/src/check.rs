//! The check of a whole file (`fdic check`, and what an editor shows as
//! one types): every model lowered (components through their instances),
//! every specification, scenario and model set resolved against its model,
//! each diagnostic once.

use crate::lower::{file_diagnostics, instance_users};
use crate::model::{FlatModel, Role};
use fdic_grammar::ast::File;
use fdic_grammar::{Code, Diagnostic};
use serde::Serialize;

/// Input names by role, in Varga's order.
#[derive(Clone, Debug, Serialize, Default)]
pub struct InputsByRole {
    pub control: Vec<String>,
    pub disturbance: Vec<String>,
    pub fault: Vec<String>,
    pub noise: Vec<String>,
    pub aux: Vec<String>,
}

/// One lowered model's signals and sizes (`fdic check`).
#[derive(Clone, Debug, Serialize)]
pub struct ModelSummary {
    pub states: Vec<String>,
    pub algebraic: Vec<String>,
    pub inputs: InputsByRole,
    pub outputs: Vec<String>,
    pub equations: usize,
    pub time: &'static str,
    pub sample_time: Option<f64>,
    pub operating_points: Vec<String>,
}

impl ModelSummary {
    pub fn of(m: &FlatModel) -> Self {
        let mut inputs = InputsByRole::default();
        for (r, idx) in m.inputs_by_role() {
            let names = idx
                .iter()
                .map(|&i| m.inputs[i].signal.name.clone())
                .collect();
            match r {
                Role::Control => inputs.control = names,
                Role::Disturbance => inputs.disturbance = names,
                Role::Fault => inputs.fault = names,
                Role::Noise => inputs.noise = names,
                Role::Aux => inputs.aux = names,
            }
        }
        ModelSummary {
            states: m.states.iter().map(|s| s.name.clone()).collect(),
            algebraic: m.algebraics.iter().map(|s| s.name.clone()).collect(),
            inputs,
            outputs: m.outputs.iter().map(|o| o.signal.name.clone()).collect(),
            equations: m.equations.len(),
            time: if m.sample_time.is_some() {
                "discrete"
            } else {
                "continuous"
            },
            sample_time: m.sample_time,
            operating_points: m
                .operating_points
                .iter()
                .map(|o| o.name.clone())
                .chain(m.trims.iter().map(|t| t.name.clone()))
                .collect(),
        }
    }
}

/// One block of the file (`fdic check`).
#[derive(Clone, Debug, Serialize)]
pub struct BlockSummary {
    pub name: String,
    pub kind: &'static str,
    pub doc: Option<String>,
    /// Instanced by another block: checked through its instances, not lowered alone.
    pub component: bool,
    pub instanced_by: Vec<String>,
    /// The lowered model's summary; `None` for components and for blocks with errors.
    pub summary: Option<ModelSummary>,
}

/// A specification or scenario of the file: its name, model and doc.
#[derive(Clone, Debug, Serialize)]
pub struct FileItem {
    pub name: String,
    pub model: String,
    pub doc: Option<String>,
}

/// A model set of the file, with its member count when it resolves.
#[derive(Clone, Debug, Serialize)]
pub struct ModelSetItem {
    pub name: String,
    pub model: String,
    pub doc: Option<String>,
    pub members: Option<usize>,
}

/// What the check of a file found.
#[derive(Clone, Debug)]
pub struct CheckReport {
    pub blocks: Vec<BlockSummary>,
    pub specs: Vec<FileItem>,
    pub scenarios: Vec<FileItem>,
    pub model_sets: Vec<ModelSetItem>,
    /// Every diagnostic once (`lower` repeats the file-level ones for every
    /// block, and an error in a component shows in every model that
    /// instances it), in the order found.
    pub diagnostics: Vec<Diagnostic>,
}

impl CheckReport {
    /// No error among the diagnostics (warnings allowed).
    pub fn ok(&self) -> bool {
        !self.diagnostics.iter().any(Diagnostic::is_error)
    }
}

/// The check of a parsed file.
pub fn check_file(file: &File) -> CheckReport {
    let users = instance_users(file);
    let file_diags = file_diagnostics(file);
    let mut diags = file_diags.clone();
    // Seen diagnostics by (code, span, message): a linear search per
    // diagnostic was quadratic (20,000 errors: 81 s).
    let mut seen: std::collections::HashSet<(Code, usize, usize, String)> = diags
        .iter()
        .map(|d| (d.code, d.span.start, d.span.end, d.message.clone()))
        .collect();
    let mut keep = |d: &Diagnostic, diags: &mut Vec<Diagnostic>| {
        if seen.insert((d.code, d.span.start, d.span.end, d.message.clone())) {
            diags.push(d.clone());
        }
    };
    let mut blocks = Vec::new();
    for b in &file.blocks {
        let instanced_by = users
            .iter()
            .find(|(m, _)| *m == b.name.name)
            .map(|(_, u)| u.clone())
            .unwrap_or_default();
        let component = !instanced_by.is_empty();
        let mut summary = None;
        if !component {
            match crate::lower::lower_with(file, &b.name.name, &file_diags) {
                Ok(m) => {
                    summary = Some(ModelSummary::of(&m));
                    for w in &m.warnings {
                        keep(w, &mut diags);
                    }
                }
                Err(ds) => {
                    for d in &ds {
                        keep(d, &mut diags);
                    }
                }
            }
        }
        blocks.push(BlockSummary {
            name: b.name.name.clone(),
            kind: b.kind.keyword(),
            doc: b.doc.clone(),
            component,
            instanced_by,
            summary,
        });
    }
    // FDI specifications: lowered (names of statements, values) here; their
    // signal names are checked against the linearized model by `fdic analyze`.
    let mut specs = Vec::new();
    for sp in &file.specs {
        if let Err(ds) = crate::fdispec::lower_spec(file, &sp.name.name) {
            for d in &ds {
                keep(d, &mut diags);
            }
        }
        specs.push(FileItem {
            name: sp.name.name.clone(),
            model: sp.model.name.clone(),
            doc: sp.doc.clone(),
        });
    }
    // Scenarios: resolved against their models.
    let mut scenarios = Vec::new();
    for sc in &file.scenarios {
        if let Err(ds) = scenario_plan(file, &sc.name.name, &file_diags) {
            for d in &ds {
                keep(d, &mut diags);
            }
        }
        scenarios.push(FileItem {
            name: sc.name.name.clone(),
            model: sc.model.name.clone(),
            doc: sc.doc.clone(),
        });
    }
    // Model sets: resolved against their models (members drawn).
    let mut model_sets = Vec::new();
    for ms in &file.modelsets {
        let resolved = crate::lower::lower_with(file, &ms.model.name, &file_diags)
            .and_then(|m| crate::modelset::lower_modelset(file, &ms.name.name, &m));
        let members = match resolved {
            Ok(plan) => Some(plan.members.len()),
            Err(ds) => {
                for d in &ds {
                    keep(d, &mut diags);
                }
                None
            }
        };
        model_sets.push(ModelSetItem {
            name: ms.name.name.clone(),
            model: ms.model.name.clone(),
            doc: ms.doc.clone(),
            members,
        });
    }
    CheckReport {
        blocks,
        specs,
        scenarios,
        model_sets,
        diagnostics: diags,
    }
}

/// The scenario `name` of `file`, resolved against its model.
pub fn scenario_plan(
    file: &fdic_grammar::ast::File,
    name: &str,
    file_diags: &[Diagnostic],
) -> Result<(crate::scenario::ScenarioPlan, crate::model::FlatModel), Vec<Diagnostic>> {
    let Some(sc) = file.scenario(name) else {
        return Err(vec![crate::scenario::unknown_scenario(file, name)]);
    };
    if file.block(&sc.model.name).is_none() {
        let names: Vec<&str> = file.blocks.iter().map(|b| b.name.name.as_str()).collect();
        return Err(vec![Diagnostic::error(
            Code::UnknownModel,
            sc.model.span,
            format!("no model named `{}`", sc.model.name),
        )
        .suggest(&sc.model.name, names.iter().copied(), None)]);
    }
    let m = crate::lower::lower_with(file, &sc.model.name, file_diags)?;
    let plan = crate::scenario::lower_scenario(file, name, &m)?;
    Ok((plan, m))
}
