//! Structural analysis: are there as many equations as unknowns, and can each
//! equation be assigned to one unknown it contains (a perfect matching of the
//! equation–unknown incidence graph)?
//!
//! The unknowns are `der(x)` for every state that appears differentiated, the
//! state itself for a state that never does (a descriptor state with a zero
//! column of `E`), and every algebraic variable (including the inputs of
//! instanced components, which connection equations must determine).
//! Matching: augmenting paths (Kuhn), O(equations · incidences).

use crate::expr::Mode;
use crate::model::{FlatModel, VarKind};
use fdic_grammar::{Code, Diagnostic};

/// One unknown of the structural problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unknown {
    Derivative(usize),
    State(usize),
    Algebraic(usize),
}

/// Incidence of each equation on the unknowns, and the unknown list.
pub fn incidence(m: &mut FlatModel) -> (Vec<Unknown>, Vec<Vec<usize>>) {
    let deps: Vec<Vec<u32>> = (0..m.equations.len())
        .map(|e| {
            let r = m.equations[e].residual;
            // Both forms: an unknown that appears only in the simulation form
            // (or only in the synthesis form) still counts.
            let s = m.arena.view(r, Mode::Simulation);
            let y = m.arena.view(r, Mode::Synthesis);
            m.arena.vars_of(&[s, y])
        })
        .collect();
    let mut differentiated = vec![false; m.nx()];
    for d in &deps {
        for &v in d {
            if let VarKind::Der(i) = m.vars[v as usize] {
                differentiated[i] = true;
            }
        }
    }
    let mut unknowns = Vec::new();
    let mut index = vec![usize::MAX; m.vars.len()];
    for (v, k) in m.vars.iter().enumerate() {
        let u = match *k {
            VarKind::Der(i) if differentiated[i] => Unknown::Derivative(i),
            VarKind::State(i) if !differentiated[i] => Unknown::State(i),
            VarKind::Algebraic(i) => Unknown::Algebraic(i),
            _ => continue,
        };
        index[v] = unknowns.len();
        unknowns.push(u);
    }
    // Derivatives first, so that `der(x) = ...` is assigned to `der(x)` and the
    // unknown left over (if any) is the one the user forgot to determine.
    let inc = deps
        .iter()
        .map(|d| {
            let mut v: Vec<usize> = d
                .iter()
                .map(|&v| index[v as usize])
                .filter(|&u| u != usize::MAX)
                .collect();
            v.sort_by_key(|&u| (!matches!(unknowns[u], Unknown::Derivative(_)), u));
            v
        })
        .collect();
    (unknowns, inc)
}

/// Maximum matching; returns `match_of_unknown[u] = Some(equation)`.
pub fn matching(nu: usize, inc: &[Vec<usize>]) -> Vec<Option<usize>> {
    let mut owner: Vec<Option<usize>> = vec![None; nu];
    fn augment(
        e: usize,
        inc: &[Vec<usize>],
        seen: &mut [bool],
        owner: &mut [Option<usize>],
    ) -> bool {
        for &u in &inc[e] {
            if seen[u] {
                continue;
            }
            seen[u] = true;
            if owner[u].is_none_or(|e2| augment(e2, inc, seen, owner)) {
                owner[u] = Some(e);
                return true;
            }
        }
        false
    }
    let mut seen = vec![false; nu];
    for e in 0..inc.len() {
        seen.iter_mut().for_each(|s| *s = false);
        augment(e, inc, &mut seen, &mut owner);
    }
    owner
}

fn name(m: &FlatModel, u: Unknown) -> String {
    match u {
        Unknown::Derivative(i) => format!("der({})", m.states[i].name),
        Unknown::State(i) => m.states[i].name.clone(),
        Unknown::Algebraic(i) => m.algebraics[i].name.clone(),
    }
}

fn list(names: &[String]) -> String {
    const MAX: usize = 8;
    let mut s = names
        .iter()
        .take(MAX)
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > MAX {
        s.push_str(&format!(" and {} more", names.len() - MAX));
    }
    s
}

/// Check the equation count and the structural regularity; push diagnostics.
pub fn check(m: &mut FlatModel, diags: &mut Vec<Diagnostic>) {
    let (unknowns, inc) = incidence(m);
    let owner = matching(unknowns.len(), &inc);
    let neq = m.equations.len();
    let nun = unknowns.len();
    let unmatched_u: Vec<String> = (0..nun)
        .filter(|&u| owner[u].is_none())
        .map(|u| name(m, unknowns[u]))
        .collect();
    let mut eq_matched = vec![false; neq];
    for e in owner.iter().flatten() {
        eq_matched[*e] = true;
    }
    let unmatched_e: Vec<usize> = (0..neq).filter(|&e| !eq_matched[e]).collect();
    let span = m.span;
    if neq < nun {
        diags.push(
            Diagnostic::error(Code::UnderDetermined, span, format!("under-determined model: {neq} equations for {nun} unknowns"))
                .label(format!("no equation determines {}", list(&unmatched_u)))
                .hint("add an equation for each of these; an instance's inputs need a connection equation such as `g1.phi_in = phi;`"),
        );
    } else if neq > nun {
        let mut d = Diagnostic::error(
            Code::OverDetermined,
            span,
            format!("over-determined model: {neq} equations for {nun} unknowns"),
        )
        .label(format!("{} equation(s) too many", neq - nun))
        .hint("remove the redundant equations, or declare the variable they should determine");
        for &e in unmatched_e.iter().take(8) {
            d = d.related(
                m.equations[e].span,
                "this equation determines no unknown of its own",
            );
        }
        diags.push(d);
    } else if !unmatched_u.is_empty() {
        let mut d = Diagnostic::error(Code::StructurallySingular, span, "structurally singular model: equations and unknowns cannot be paired")
            .label(format!("no equation can determine {}", list(&unmatched_u)))
            .hint("some equations determine the same variables; check which variable each equation is for");
        for &e in unmatched_e.iter().take(8) {
            d = d.related(m.equations[e].span, "left without an unknown");
        }
        diags.push(d);
    }
}
