//! What every command needs before its own work: a model file opened in a
//! compiler session ([`fdic_compiler::session::Session`]: parsed once, each
//! specification's outcome and bank computed once and shared by the
//! commands' queries), a specification named on the command line found, and
//! the session's errors rendered. Commands use this module and
//! [`crate::prepared`], never one another.

use crate::{read, report, MODEL_ERROR, USAGE};
use fdic_compiler::bank::FilterBank;
pub use fdic_compiler::pipeline::{AnalyzeOptions, Outcome, PipelineError};
use fdic_compiler::session::{answer, Session, SessionError, SourceId};
use std::io::Write;
use std::sync::Arc;

/// The tool version written into banks and generated sources.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A model file opened in a session, parsed.
pub struct Front {
    session: Session,
    id: SourceId,
    path: String,
    src: Arc<str>,
    file: Arc<Result<fdic_grammar::ast::File, SessionError>>,
}

impl Front {
    /// The model file at `path` (`-`: standard input), read and parsed
    /// (diagnostics written; `Err` carries the exit code).
    pub(crate) fn load(path: &str, err: &mut dyn Write) -> Result<Front, i32> {
        let text = read(path, err).ok_or(USAGE)?;
        let mut session = Session::new();
        let id = session.add_source(path, &text);
        let front = |e: SessionError| render(path, &text, &e, err);
        let file = session.file(id).map_err(front)?;
        if let Err(e) = file.as_ref() {
            return Err(render(path, &text, e, err));
        }
        let src = session.text(id).map_err(|e| render(path, &text, &e, err))?;
        Ok(Front {
            session,
            id,
            path: path.to_string(),
            src,
            file,
        })
    }

    /// The session and the file's id in it (for queries of its own).
    pub fn session(&self) -> (&Session, SourceId) {
        (&self.session, self.id)
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    pub fn src(&self) -> &str {
        &self.src
    }

    /// The parsed file.
    pub fn file(&self) -> &fdic_grammar::ast::File {
        match self.file.as_ref() {
            Ok(f) => f,
            Err(_) => unreachable!("Front::load keeps only files that parse"),
        }
    }

    /// One specification run end to end (the session's outcome, an owned
    /// copy for the caller's rendering). `Err` carries the exit code
    /// (diagnostics written).
    pub(crate) fn outcome(
        &self,
        name: &str,
        run: AnalyzeOptions,
        err: &mut dyn Write,
    ) -> Result<Outcome, i32> {
        require_spec(self.file(), name, &self.path, err)?;
        let o = self
            .session
            .outcome(self.id, name, run)
            .map_err(|e| self.render(&e, err))?;
        answer(&o).cloned().map_err(|e| self.render(&e, err))
    }

    /// A model of the session's parsed file lowered, owned by the caller
    /// (who linearizes it, which grows its arena): computed here rather
    /// than cloned from the session's memo, which would hold a second copy
    /// (on a 200-state `linear` block, 16 MiB and 10% of `fdic inspect`).
    /// Its warnings are the caller's to report; `Err` carries the exit code
    /// (diagnostics written).
    pub(crate) fn lowered(
        &self,
        model: &str,
        err: &mut dyn Write,
    ) -> Result<fdic_compiler::model::FlatModel, i32> {
        fdic_compiler::lower(self.file(), model).map_err(|ds| {
            report(&self.path, &self.src, &ds, err);
            MODEL_ERROR
        })
    }

    /// A specification's verified bank (the session's, computed once per
    /// specification however many commands or scenarios ask).
    pub(crate) fn bank(&self, name: &str, err: &mut dyn Write) -> Result<FilterBank, i32> {
        bank_in(&self.session, self.id, name, err)
    }

    fn render(&self, e: &SessionError, err: &mut dyn Write) -> i32 {
        render(&self.path, &self.src, e, err)
    }
}

/// A specification's verified bank from a session (errors written, exit
/// code returned).
pub(crate) fn bank_in(
    s: &Session,
    id: SourceId,
    name: &str,
    err: &mut dyn Write,
) -> Result<FilterBank, i32> {
    let path = s.name(id).unwrap_or_default();
    let src: std::sync::Arc<str> = s.text(id).unwrap_or_else(|_| "".into());
    let parsed = s.file(id).map_err(|e| render(&path, &src, &e, err))?;
    let file = answer(&parsed).map_err(|e| render(&path, &src, &e, err))?;
    require_spec(file, name, &path, err)?;
    let b = s
        .bank(id, name, VERSION)
        .map_err(|e| render(&path, &src, &e, err))?;
    answer(&b)
        .cloned()
        .map_err(|e| render(&path, &src, &e, err))
}

/// A session's error written as the CLI writes it: diagnostics rendered
/// against the source, a numerical failure as one `error:` line. The exit
/// code of a model error.
pub(crate) fn render(path: &str, src: &str, e: &SessionError, err: &mut dyn Write) -> i32 {
    match e {
        PipelineError::Diagnostics(ds) => report(path, src, ds, err),
        PipelineError::Failed(m) => {
            let _ = writeln!(err, "error: {m}");
        }
    }
    MODEL_ERROR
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

/// Where a bank comes from.
pub enum BankSource<'a> {
    /// Synthesized from a specification of a model file.
    Spec { file: &'a str, spec: &'a str },
    /// A bank file, and optionally the model file it was made from.
    Bank {
        bank: &'a str,
        model: Option<&'a str>,
    },
}

/// The verified bank of a source (errors written, exit code returned).
pub fn bank_of(source: &BankSource<'_>, err: &mut dyn Write) -> Result<FilterBank, i32> {
    match *source {
        BankSource::Bank { bank: path, model } => {
            let text = crate::read_input(path, crate::InputKind::Bank, err).ok_or(USAGE)?;
            let bank = FilterBank::from_json(&text).map_err(|e| {
                let _ = writeln!(
                    err,
                    "error: `{path}`: {e}\n  help: a bank file is the `<spec>.bank.json` that `fdic synthesize` writes; it is verified again on loading"
                );
                MODEL_ERROR
            })?;
            if let Some(file) = model {
                let src = crate::read(file, err).ok_or(USAGE)?;
                bank.check_against_model(&src).map_err(|e| {
                    let _ = writeln!(err, "error: `{path}` against `{file}`: {e}");
                    MODEL_ERROR
                })?;
            }
            Ok(bank)
        }
        BankSource::Spec { file, spec } => Front::load(file, err)?.bank(spec, err),
    }
}
