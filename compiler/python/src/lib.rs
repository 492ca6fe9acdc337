//! `fdic._native`: the compiler session ([`fdic_compiler::session`]) for
//! Python. Every query answers with plain data (JSON text, strings, lists)
//! that the pure-Python package `fdic` turns into numpy arrays,
//! python-control systems and pandas frames; errors raise `NativeError`
//! with a JSON payload (the diagnostics with their code, message, place
//! and hint) that the package re-raises as `fdic.DiagnosticError`. The
//! interpreter lock is released during every computation.

use fdic_compiler::pipeline::AnalyzeOptions;
use fdic_compiler::session::{answer, line_col, Session, SessionError, SourceId};
use pyo3::prelude::*;
use serde_json::{json, Value};

pyo3::create_exception!(_native, NativeError, pyo3::exceptions::PyException);

/// The JSON payload of an error: `{"kind", "message", "diagnostics"}`.
fn error_payload(s: &Session, id: Option<SourceId>, e: &SessionError) -> String {
    let (name, text) = match id {
        Some(id) => (
            s.name(id).unwrap_or_default(),
            s.text(id).map(|t| t.to_string()).unwrap_or_default(),
        ),
        None => (String::new(), String::new()),
    };
    let v = match e {
        SessionError::Diagnostics(ds) => {
            let diags: Vec<Value> = ds
                .iter()
                .map(|d| {
                    let (line, column) = line_col(&text, d.span.start);
                    let (end_line, end_column) = line_col(&text, d.span.end);
                    json!({
                        "code": d.code.as_str(),
                        "message": d.message,
                        "label": d.label,
                        "hint": d.hint,
                        "file": name,
                        "start": d.span.start,
                        "end": d.span.end,
                        "line": line,
                        "column": column,
                        "end_line": end_line,
                        "end_column": end_column,
                    })
                })
                .collect();
            json!({"kind": "diagnostics", "message": e.to_string(), "diagnostics": diags})
        }
        SessionError::Failed(m) => json!({"kind": "failed", "message": m, "diagnostics": []}),
    };
    v.to_string()
}

/// Run `f` on a thread with the command line's stack (256 MiB: lowering
/// and linearizing recurse over expression trees, and a Python thread's
/// stack is a few MiB), the session shared with it.
fn big_stack<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    std::thread::scope(|sc| {
        std::thread::Builder::new()
            .stack_size(256 << 20)
            .spawn_scoped(sc, f)
            .expect("a worker thread")
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
    })
}

fn matrix(m: &faer::Mat<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|i| Value::Array((0..m.ncols()).map(|j| json!(m[(i, j)])).collect()))
            .collect(),
    )
}

/// A session of `.ema` sources (see the package `fdic`).
#[pyclass(module = "fdic._native")]
struct NativeSession {
    inner: Session,
}

impl NativeSession {
    fn id(&self, i: usize) -> PyResult<SourceId> {
        self.inner.source_id(i).ok_or_else(|| {
            NativeError::new_err(error_payload(
                &self.inner,
                None,
                &SessionError::Failed(format!("no source {i} in this session")),
            ))
        })
    }
    fn fail(&self, id: SourceId, e: &SessionError) -> PyErr {
        NativeError::new_err(error_payload(&self.inner, Some(id), e))
    }
}

#[pymethods]
impl NativeSession {
    #[new]
    fn new() -> Self {
        NativeSession {
            inner: Session::new(),
        }
    }

    /// Read a file into the session; its index.
    fn open(&mut self, path: &str) -> PyResult<usize> {
        self.inner
            .open(path)
            .map(|id| id.index())
            .map_err(|e| NativeError::new_err(error_payload(&self.inner, None, &e)))
    }

    /// Add a source given as text; its index.
    fn add(&mut self, name: &str, text: &str) -> usize {
        self.inner.add_source(name, text).index()
    }

    /// Replace a source's text (what its old text produced is dropped).
    fn set_text(&mut self, source: usize, text: &str) -> PyResult<()> {
        let id = self.id(source)?;
        self.inner.set_text(id, text).map_err(|e| self.fail(id, &e))
    }

    fn text(&self, source: usize) -> PyResult<String> {
        let id = self.id(source)?;
        self.inner
            .text(id)
            .map(|t| t.to_string())
            .map_err(|e| self.fail(id, &e))
    }

    /// `[models, specs, scenarios]` declared by the source.
    fn names(&self, source: usize) -> PyResult<(Vec<String>, Vec<String>, Vec<String>)> {
        let id = self.id(source)?;
        let s = &self.inner;
        let m = s.models(id).map_err(|e| self.fail(id, &e))?;
        let f = s.specs(id).map_err(|e| self.fail(id, &e))?;
        let c = s.scenarios(id).map_err(|e| self.fail(id, &e))?;
        Ok((m, f, c))
    }

    /// The linearization of a model's synthesis form at an operating point,
    /// as JSON; with `standard`, in standard form `E = I` (the proper part
    /// of a descriptor system brought to `ẋ = Ax + Bu`; an improper one
    /// is an error).
    #[pyo3(signature = (source, model, at=None, standard=false))]
    fn linearize(
        &self,
        py: Python<'_>,
        source: usize,
        model: &str,
        at: Option<String>,
        standard: bool,
    ) -> PyResult<String> {
        let id = self.id(source)?;
        let s = &self.inner;
        let r: Result<String, SessionError> = py.detach(|| big_stack(|| {
            let lin = s.linearization(id, model, at.as_deref())?;
            let lin = answer(&lin)?;
            let mut sys = lin.system.clone();
            if standard {
                sys = fdic_compiler::numerics::gss2ss(&sys, &Default::default()).map_err(|e| {
                    SessionError::Failed(format!(
                        "model `{model}` has no standard form (E singular and the transfer matrix improper): {e}"
                    ))
                })?;
            }
            let g = sys.groups;
            Ok(json!({
                "model": lin.model,
                "operating_point": lin.operating_point.name,
                "max_derivative": lin.operating_point.max_derivative,
                "rank_e": lin.rank_e,
                "standard": standard || sys.e.is_none(),
                "states": sys.state_names,
                "inputs": sys.input_names,
                "outputs": sys.output_names,
                "groups": {"controls": g.controls, "disturbances": g.disturbances, "faults": g.faults, "noise": g.noise, "aux": g.aux},
                "E": sys.e.as_ref().map(matrix),
                "A": matrix(&sys.a),
                "B": matrix(&sys.b),
                "C": matrix(&sys.c),
                "D": matrix(&sys.d),
                "sample_time": sys.ts,
            })
            .to_string())
        }));
        r.map_err(|e| self.fail(id, &e))
    }

    /// A specification's analysis report (`fdic analyze --format json`'s
    /// object): signatures, feasibility, the bank's filters and checks.
    #[pyo3(signature = (source, spec, achievable=false))]
    fn analyze(
        &self,
        py: Python<'_>,
        source: usize,
        spec: &str,
        achievable: bool,
    ) -> PyResult<String> {
        let id = self.id(source)?;
        let s = &self.inner;
        let run = AnalyzeOptions {
            achievable,
            ..Default::default()
        };
        let r: Result<String, SessionError> = py.detach(|| {
            big_stack(|| {
                let o = s.outcome(id, spec, run)?;
                let o = answer(&o)?;
                serde_json::to_string(&o.report)
                    .map_err(|e| SessionError::Failed(format!("report: {e}")))
            })
        });
        r.map_err(|e| self.fail(id, &e))
    }

    /// A specification's filter bank (`fdic.bank/3` JSON).
    fn synthesize(&self, py: Python<'_>, source: usize, spec: &str) -> PyResult<String> {
        let id = self.id(source)?;
        let s = &self.inner;
        let r: Result<String, SessionError> = py.detach(|| {
            big_stack(|| {
                let b = s.bank(id, spec, fdic::front::VERSION)?;
                let b = answer(&b)?;
                Ok(b.to_json())
            })
        });
        r.map_err(|e| self.fail(id, &e))
    }

    /// The generated sources of a specification's bank: `(name, text)` per
    /// file; `target` is `"c"` or `"rust"`.
    #[pyo3(signature = (source, spec, target, float=false))]
    fn compile(
        &self,
        py: Python<'_>,
        source: usize,
        spec: &str,
        target: &str,
        float: bool,
    ) -> PyResult<Vec<(String, String)>> {
        let id = self.id(source)?;
        let s = &self.inner;
        let t = match target {
            "c" | "c99" | "C" => fdic_compiler::codegen::Target::C,
            "rust" | "rs" => fdic_compiler::codegen::Target::Rust,
            other => {
                return Err(self.fail(
                    id,
                    &SessionError::Failed(format!(
                        "unknown target `{other}`: expected \"c\" or \"rust\""
                    )),
                ))
            }
        };
        let r: Result<Vec<(String, String)>, SessionError> = py.detach(|| {
            big_stack(|| {
                let b = s.bank(id, spec, fdic::front::VERSION)?;
                let b = answer(&b)?;
                let opts = fdic_compiler::codegen::CodegenOptions {
                    float,
                    ..Default::default()
                };
                fdic_compiler::codegen::generate(b, t, opts)
                    .map(|fs| fs.into_iter().map(|f| (f.name, f.text)).collect())
                    .map_err(|e| SessionError::Failed(format!("specification `{spec}`: {e:?}")))
            })
        });
        r.map_err(|e| self.fail(id, &e))
    }

    /// A scenario simulated (with its monitoring bank in the loop when it
    /// names one), as the CSV `fdic simulate` writes.
    #[pyo3(signature = (source, scenario, duration=None, seed=0))]
    fn simulate(
        &self,
        py: Python<'_>,
        source: usize,
        scenario: &str,
        duration: Option<f64>,
        seed: u64,
    ) -> PyResult<String> {
        let id = self.id(source)?;
        let s = &self.inner;
        let r: Result<String, SessionError> = py.detach(|| {
            big_stack(|| {
                // Errors in the form of the command line's (diagnostics
                // rendered against the source); the session parses and
                // synthesizes the monitoring bank once.
                answer(&s.file(id)?)?;
                let mut err = Vec::new();
                let failed = |err: &[u8]| {
                    SessionError::Failed(String::from_utf8_lossy(err).trim().to_string())
                };
                let mut prepared =
                    fdic::prepared::prepare(s, id, scenario, &mut err).map_err(|_| failed(&err))?;
                if let Some(d) = duration {
                    prepared
                        .set_duration(d)
                        .map_err(|m| SessionError::Failed(format!("scenario `{scenario}`: {m}")))?;
                }
                let run = prepared
                    .run(seed)
                    .map_err(|m| SessionError::Failed(format!("scenario `{scenario}`: {m}")))?;
                Ok(fdic::simulate::to_csv(&run))
            })
        });
        r.map_err(|e| self.fail(id, &e))
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeSession>()?;
    m.add("NativeError", m.py().get_type::<NativeError>())?;
    m.add("VERSION", fdic::front::VERSION)?;
    Ok(())
}
