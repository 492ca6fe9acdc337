//! The compiler as a library: one [`Session`] behind every front end.
//!
//! A session holds `.ema` sources (files or strings) and answers queries
//! about them on demand: the parsed file, the models, specifications and
//! scenarios it declares, a lowered model, a linearization at an operating
//! point, a specification's outcome (signatures, bank, verification) and its
//! filter bank. Each answer is computed once and memoized under the inputs
//! it depends on — the source's text (by content hash) and the query's
//! arguments — so that a changed source ([`Session::set_text`]) invalidates
//! exactly what was computed from it, and an unchanged one answers from the
//! memo (the design of rust-analyzer's and Typst's incremental compilers,
//! here with whole-source granularity: a query depends on its source's
//! text and nothing else).
//!
//! Errors are data: [`SessionError`] carries the diagnostics with their
//! spans (and line/column through [`line_col`]); the caller renders them.
//!
//! ```
//! use fdic_compiler::pipeline::AnalyzeOptions;
//! use fdic_compiler::session::{answer, Session};
//!
//! let src = "model M \"first order\" {
//!     parameter a = 2;
//!     input u : control;
//!     input f : fault;
//!     state x;
//!     output y = x;
//!     der(x) = -a*x + u + f;
//! }
//! fdi S for M \"detect f\" {
//!     signature [1];
//! }
//! ";
//! let mut s = Session::new();
//! let id = s.add_source("m.ema", src);
//! assert_eq!(s.specs(id).unwrap(), ["S"]);
//! let lin = s.linearization(id, "M", None).unwrap();
//! assert_eq!(answer(&lin).unwrap().system.a[(0, 0)], -2.0);
//! let outcome = s.outcome(id, "S", AnalyzeOptions::default()).unwrap();
//! let report = &answer(&outcome).unwrap().report;
//! assert_eq!(report.bank.len(), 1);
//! // An edit: the next query sees the new text.
//! s.set_text(id, &src.replace("a = 2", "a = 3")).unwrap();
//! let lin = s.linearization(id, "M", None).unwrap();
//! assert_eq!(answer(&lin).unwrap().system.a[(0, 0)], -3.0);
//! ```

use crate::bank::FilterBank;
use crate::check::CheckReport;
use crate::linearize::Linearization;
use crate::model::FlatModel;
use crate::pipeline::{AnalyzeOptions, Outcome};
use crate::scenario::ScenarioPlan;
use fdic_grammar::ast::File;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// A source held by a session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SourceId(usize);

impl SourceId {
    /// Its index in the session (stable while the session lives).
    pub fn index(self) -> usize {
        self.0
    }
}

/// Why a query has no answer: the source is wrong (diagnostics with spans
/// into its text), or a numerical stage or a file operation failed — the
/// pipeline's own error.
pub use crate::pipeline::PipelineError as SessionError;

/// The value of a memoized answer, or its error.
pub fn answer<T>(r: &Arc<Result<T, SessionError>>) -> Result<&T, SessionError> {
    r.as_ref().as_ref().map_err(|e| e.clone())
}

/// The 1-based line and column of a byte offset of `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

struct Source {
    /// The path it was read from, or the name it was given.
    name: String,
    text: Arc<str>,
    hash: u64,
}

/// A memo: answers by key, the key starting with the source's text hash.
type Memo<T> = Mutex<HashMap<(u64, String), Arc<Result<T, SessionError>>>>;

/// Counts of the computations a session ran (not answered from its memo).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Computed {
    pub parses: usize,
    pub lowerings: usize,
    pub linearizations: usize,
    pub outcomes: usize,
    pub banks: usize,
}

/// The sources and everything computed from them (see the module docs).
#[derive(Default)]
pub struct Session {
    sources: Vec<Option<Source>>,
    parsed: Memo<File>,
    lowered: Memo<FlatModel>,
    linearized: Memo<Linearization>,
    outcomes: Memo<Outcome>,
    banks: Memo<FilterBank>,
    checks: Memo<CheckReport>,
    scenarios: Memo<(ScenarioPlan, FlatModel)>,
    computed: Mutex<Computed>,
}

fn hash_text(text: &str) -> u64 {
    let mut h = crate::fnv::Fnv1a::default();
    h.bytes(text.as_bytes());
    h.finish()
}

impl Session {
    pub fn new() -> Session {
        Session::default()
    }

    /// Read the file at `path` into the session.
    pub fn open(&mut self, path: &str) -> Result<SourceId, SessionError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SessionError::Failed(format!("cannot read `{path}`: {e}")))?;
        Ok(self.add_source(path, &text))
    }

    /// Add a source given as text, under `name` (a path or any label).
    pub fn add_source(&mut self, name: &str, text: &str) -> SourceId {
        self.sources.push(Some(Source {
            name: name.to_string(),
            text: Arc::from(text),
            hash: hash_text(text),
        }));
        SourceId(self.sources.len() - 1)
    }

    /// Replace a source's text: what was computed from the old text is
    /// dropped, what the new text needs is computed when asked.
    pub fn set_text(&mut self, id: SourceId, text: &str) -> Result<(), SessionError> {
        let old = self.source(id)?.hash;
        let hash = hash_text(text);
        if hash == old {
            return Ok(());
        }
        if let Some(Some(s)) = self.sources.get_mut(id.0) {
            s.text = Arc::from(text);
            s.hash = hash;
        }
        // (Another source with the old text keeps its answers.)
        let still_used = self.sources.iter().flatten().any(|s| s.hash == old);
        if !still_used {
            self.forget(old);
        }
        Ok(())
    }

    /// Drop a source and what was computed from it.
    pub fn remove(&mut self, id: SourceId) -> Result<(), SessionError> {
        let old = self.source(id)?.hash;
        self.sources[id.0] = None;
        if !self.sources.iter().flatten().any(|s| s.hash == old) {
            self.forget(old);
        }
        Ok(())
    }

    fn forget(&self, hash: u64) {
        fn drop_hash<T>(memo: &Memo<T>, hash: u64) {
            memo.lock()
                .expect("session lock")
                .retain(|k, _| k.0 != hash);
        }
        drop_hash(&self.parsed, hash);
        drop_hash(&self.lowered, hash);
        drop_hash(&self.linearized, hash);
        drop_hash(&self.outcomes, hash);
        drop_hash(&self.banks, hash);
        drop_hash(&self.checks, hash);
        drop_hash(&self.scenarios, hash);
    }

    fn source(&self, id: SourceId) -> Result<&Source, SessionError> {
        self.sources
            .get(id.0)
            .and_then(|s| s.as_ref())
            .ok_or_else(|| SessionError::Failed(format!("no source {}", id.0)))
    }

    /// The source with index `i`, if the session holds it.
    pub fn source_id(&self, i: usize) -> Option<SourceId> {
        self.sources
            .get(i)
            .and_then(|s| s.as_ref())
            .map(|_| SourceId(i))
    }

    /// The source's text.
    pub fn text(&self, id: SourceId) -> Result<Arc<str>, SessionError> {
        Ok(self.source(id)?.text.clone())
    }

    /// The path or name the source was given under.
    pub fn name(&self, id: SourceId) -> Result<String, SessionError> {
        Ok(self.source(id)?.name.clone())
    }

    /// What the session computed so far (for tests of the memo and for
    /// benchmarks).
    pub fn computed(&self) -> Computed {
        *self.computed.lock().expect("session lock")
    }

    fn memo<T>(
        &self,
        memo: &Memo<T>,
        id: SourceId,
        key: String,
        compute: impl FnOnce(&Session) -> Result<T, SessionError>,
    ) -> Result<Arc<Result<T, SessionError>>, SessionError> {
        let k = (self.source(id)?.hash, key);
        if let Some(hit) = memo.lock().expect("session lock").get(&k) {
            return Ok(hit.clone());
        }
        let v = Arc::new(compute(self));
        memo.lock().expect("session lock").insert(k, v.clone());
        Ok(v)
    }

    /// The parsed file (parsed once per text).
    pub fn file(&self, id: SourceId) -> Result<Arc<Result<File, SessionError>>, SessionError> {
        let text = self.text(id)?;
        self.memo(&self.parsed, id, String::new(), |s| {
            s.computed.lock().expect("session lock").parses += 1;
            fdic_grammar::parse(&text).map_err(|d| SessionError::Diagnostics(vec![d]))
        })
    }

    fn with_file<T>(
        &self,
        id: SourceId,
        f: impl FnOnce(&File) -> Result<T, SessionError>,
    ) -> Result<T, SessionError> {
        f(answer(&self.file(id)?)?)
    }

    /// The names of the models (and other blocks a specification can name:
    /// `transfer`, `linear`) the source declares, in order.
    pub fn models(&self, id: SourceId) -> Result<Vec<String>, SessionError> {
        self.with_file(id, |f| {
            Ok(f.blocks.iter().map(|b| b.name.name.clone()).collect())
        })
    }

    /// The names of the FDI specifications, in order.
    pub fn specs(&self, id: SourceId) -> Result<Vec<String>, SessionError> {
        self.with_file(id, |f| {
            Ok(f.specs.iter().map(|s| s.name.name.clone()).collect())
        })
    }

    /// The names of the scenarios, in order.
    pub fn scenarios(&self, id: SourceId) -> Result<Vec<String>, SessionError> {
        self.with_file(id, |f| {
            Ok(f.scenarios.iter().map(|s| s.name.name.clone()).collect())
        })
    }

    /// The check of the whole file ([`crate::check::check_file`]): every
    /// diagnostic once, the blocks' summaries; `Err` only when the file
    /// does not parse.
    pub fn check(
        &self,
        id: SourceId,
    ) -> Result<Arc<Result<CheckReport, SessionError>>, SessionError> {
        self.memo(&self.checks, id, String::new(), |s| {
            s.with_file(id, |f| Ok(crate::check::check_file(f)))
        })
    }

    /// A scenario resolved against its model (the model lowered for the
    /// run), [`crate::check::scenario_plan`].
    pub fn scenario(
        &self,
        id: SourceId,
        name: &str,
    ) -> Result<Arc<Result<(ScenarioPlan, FlatModel), SessionError>>, SessionError> {
        self.memo(&self.scenarios, id, name.to_string(), |s| {
            s.with_file(id, |f| {
                let file_diags = crate::lower::file_diagnostics(f);
                crate::check::scenario_plan(f, name, &file_diags).map_err(SessionError::Diagnostics)
            })
        })
    }

    /// A model lowered (flattened, units checked).
    pub fn lowered(
        &self,
        id: SourceId,
        model: &str,
    ) -> Result<Arc<Result<FlatModel, SessionError>>, SessionError> {
        self.memo(&self.lowered, id, model.to_string(), |s| {
            s.with_file(id, |f| {
                s.computed.lock().expect("session lock").lowerings += 1;
                crate::lower(f, model).map_err(SessionError::Diagnostics)
            })
        })
    }

    /// A model's synthesis form linearized at the operating point `at`
    /// (its default point when `None`).
    pub fn linearization(
        &self,
        id: SourceId,
        model: &str,
        at: Option<&str>,
    ) -> Result<Arc<Result<Linearization, SessionError>>, SessionError> {
        let key = format!("{model}\u{0}{}", at.unwrap_or(""));
        self.memo(&self.linearized, id, key, |s| {
            let mut m = answer(&s.lowered(id, model)?)?.clone();
            s.computed.lock().expect("session lock").linearizations += 1;
            if let Some(n) = at {
                if !crate::linearize::has_point(&m, n) {
                    return Err(SessionError::Failed(format!(
                        "model `{model}` has no operating point `{n}`"
                    )));
                }
            }
            crate::linearize(&mut m, at).map_err(|d| SessionError::Diagnostics(vec![d]))
        })
    }

    /// A specification run end to end ([`crate::pipeline::run`]): its
    /// signatures, feasibility, bank and verification.
    pub fn outcome(
        &self,
        id: SourceId,
        spec: &str,
        run: AnalyzeOptions,
    ) -> Result<Arc<Result<Outcome, SessionError>>, SessionError> {
        let key = format!("{spec}\u{0}{run:?}");
        let text = self.text(id)?;
        self.memo(&self.outcomes, id, key, |s| {
            s.with_file(id, |f| {
                if f.spec(spec).is_none() {
                    let names: Vec<&str> = f.specs.iter().map(|x| x.name.name.as_str()).collect();
                    return Err(SessionError::Failed(format!(
                        "no FDI specification `{spec}` (the file has: {})",
                        if names.is_empty() {
                            "none".to_string()
                        } else {
                            names.join(", ")
                        }
                    )));
                }
                s.computed.lock().expect("session lock").outcomes += 1;
                crate::pipeline::run(&text, f, spec, run)
            })
        })
    }

    /// A specification's filter bank (from its default outcome), stamped
    /// with `version`.
    pub fn bank(
        &self,
        id: SourceId,
        spec: &str,
        version: &str,
    ) -> Result<Arc<Result<FilterBank, SessionError>>, SessionError> {
        let key = format!("{spec}\u{0}{version}");
        let text = self.text(id)?;
        self.memo(&self.banks, id, key, |s| {
            let outcome = s.outcome(id, spec, AnalyzeOptions::default())?;
            let o = answer(&outcome)?;
            s.computed.lock().expect("session lock").banks += 1;
            FilterBank::build(o, &text, version)
                .map_err(|e| SessionError::Failed(format!("specification `{spec}`: {e}")))
        })
    }
}

/// A session can be shared with a worker thread (a language server's, or a
/// Python caller's with the interpreter lock released).
#[allow(dead_code)]
fn assert_send_sync() {
    fn is<T: Send + Sync>() {}
    is::<Session>();
}

#[cfg(test)]
mod tests {
    use super::*;

    const SRC: &str = "model M \"first order\" {\n    parameter a = 2;\n    input u : control;\n    input f : fault;\n    state x;\n    output y = x;\n    der(x) = -a*x + u + f;\n}\nfdi S for M \"one fault\" {\n    signature [1];\n}\n";

    #[test]
    fn answers_are_computed_once_and_invalidated_by_an_edit() {
        let mut s = Session::new();
        let id = s.add_source("m.ema", SRC);
        assert_eq!(s.models(id).unwrap(), vec!["M".to_string()]);
        assert_eq!(s.specs(id).unwrap(), vec!["S".to_string()]);
        let lin = s.linearization(id, "M", None).unwrap();
        let lin = answer(&lin).unwrap();
        assert_eq!(lin.system.order(), 1);
        assert!((lin.system.a[(0, 0)] + 2.0).abs() < 1e-12);
        let o = s.outcome(id, "S", AnalyzeOptions::default()).unwrap();
        assert!(o.as_ref().is_ok());
        // Asked again: answered from the memo.
        let _ = s.linearization(id, "M", None).unwrap();
        let _ = s.outcome(id, "S", AnalyzeOptions::default()).unwrap();
        let c = s.computed();
        assert_eq!(
            (c.parses, c.lowerings, c.linearizations, c.outcomes),
            (1, 1, 1, 1)
        );
        // An edit: the new text's answers, computed anew.
        s.set_text(id, &SRC.replace("a = 2", "a = 5")).unwrap();
        let lin = s.linearization(id, "M", None).unwrap();
        let lin = answer(&lin).unwrap();
        assert!((lin.system.a[(0, 0)] + 5.0).abs() < 1e-12);
        assert_eq!(s.computed().parses, 2);
        // The same text again is the same answer, no work.
        s.set_text(id, &SRC.replace("a = 2", "a = 5")).unwrap();
        let _ = s.linearization(id, "M", None).unwrap();
        assert_eq!(s.computed().linearizations, 2);
    }

    #[test]
    fn the_file_check_is_data_and_follows_edits() {
        let mut s = Session::new();
        let id = s.add_source("m.ema", SRC);
        let c = s.check(id).unwrap();
        let c = answer(&c).unwrap();
        assert!(c.ok(), "{:?}", c.diagnostics);
        assert_eq!(c.blocks.len(), 1);
        assert_eq!(c.specs[0].name, "S");
        // A misspelled parameter: an error with its place, in the new text's check.
        let bad = SRC.replace("-a*x", "-b*x");
        s.set_text(id, &bad).unwrap();
        let c = s.check(id).unwrap();
        let c = answer(&c).unwrap();
        assert!(!c.ok());
        let d = c.diagnostics.iter().find(|d| d.is_error()).unwrap();
        assert_eq!(&bad[d.span.start..d.span.end], "b");
    }

    #[test]
    fn diagnostics_are_data_with_their_place() {
        let mut s = Session::new();
        let bad = "model M {\n    parameter k = ;\n}\n";
        let id = s.add_source("bad.ema", bad);
        match s.models(id) {
            Err(SessionError::Diagnostics(ds)) => {
                let (line, col) = line_col(bad, ds[0].span.start);
                assert_eq!(line, 2, "{ds:?}");
                assert!(col > 1);
            }
            other => panic!("{:?}", other.map(|_| ())),
        }
        let id = s.add_source("m.ema", SRC);
        assert!(matches!(
            s.outcome(id, "Nope", AnalyzeOptions::default()).unwrap().as_ref(),
            Err(SessionError::Failed(m)) if m.contains("`Nope`") && m.contains("S")
        ));
    }
}
