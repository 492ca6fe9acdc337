//! `fdic validate`: the bank of a specification on every scenario that
//! monitors it, thresholds from the fault-free runs, a table per fault, and
//! Monte Carlo runs over the scenarios' parameter ranges on every core.

use crate::front::Front;
use crate::prepared::prepare;
use crate::{Format, MODEL_ERROR, OK, USAGE};
use fdic_compiler::pipeline::fmt_num;
use fdic_runtime::compiled::CompiledModel;
use fdic_runtime::simulate::{self, Rng};
use fdic_runtime::validate::{score, spread, thresholds_from, Outcome, Spread};
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

#[derive(Serialize)]
struct FaultRow {
    scenario: String,
    faults: Vec<String>,
    runs: usize,
    detected: usize,
    isolated: usize,
    missed: usize,
    false_alarms: usize,
    wrong_isolations: usize,
    detection_time: Option<Spread>,
    isolation_time: Option<Spread>,
    /// Per residual: in how many runs it fired after the onset, and its
    /// median first-firing time.
    residual_fired: Vec<(usize, Option<f64>)>,
    /// With several faults at once: the residuals that must fire together
    /// (the union of the faults' columns); `isolated` counts the runs in
    /// which exactly these fired.
    expected_pattern: Option<Vec<bool>>,
    /// The isolation logic's final answers, with the number of runs each.
    answers: Vec<(String, usize)>,
}

#[derive(Serialize)]
struct Report {
    bank: String,
    residuals: Vec<String>,
    faults: Vec<String>,
    signature: Vec<Vec<bool>>,
    margin: f64,
    persistence: u32,
    runs_per_scenario: usize,
    fault_free: Vec<String>,
    peak_theta: Vec<f64>,
    thresholds: Vec<f64>,
    previous_thresholds: Vec<f64>,
    fault_free_false_alarms: usize,
    fault_cases: Vec<FaultRow>,
    outcomes: Vec<Outcome>,
    threads: usize,
    wall_seconds: f64,
    runs_per_second: f64,
}

/// A run and the parameters it drew, or why it failed.
type JobResult = Result<(simulate::Run, Vec<(String, f64)>), String>;

/// A finished job: its index, the run and the parameters it drew.
type DoneRun = (usize, (simulate::Run, Vec<(String, f64)>));

/// One simulation job: a scenario and a run index (0 is nominal).
struct Job {
    scenario: usize,
    run: usize,
}

/// The margins `--margin` accepts: a threshold within six decades of the
/// largest fault-free θ (a threshold 1e100 times it, or 1e-310 times it,
/// is no threshold).
pub const MARGIN_RANGE: (f64, f64) = (1e-6, 1e6);

/// The most runs per scenario of one validation.
pub const MAX_RUNS: usize = 1_000_000;

/// `fdic validate`: the arguments checked, the monitored scenarios
/// prepared, the campaign's budget checked and run, thresholds from the
/// fault-free runs, every run scored, the report (and `--write-thresholds`).
#[allow(clippy::too_many_arguments)]
pub fn validate_cmd(
    path: &str,
    spec: &str,
    runs: usize,
    margin: f64,
    duration: Option<f64>,
    write_thresholds: bool,
    html: Option<&str>,
    format: Format,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    if let Err(c) = check_arguments(runs, margin, duration, err) {
        return c;
    }
    let front = match Front::load(path, err) {
        Ok(v) => v,
        Err(c) => return c,
    };
    let ast = front.file();
    if let Err(c) = crate::front::require_spec(ast, spec, path, err) {
        return c;
    }
    let prepared = match monitored_scenarios(&front, spec, duration, err) {
        Ok(p) => p,
        Err(c) => return c,
    };
    let bank = prepared[0]
        .bank
        .clone()
        .expect("monitored scenarios have a bank");
    let persistence = bank.evaluation().persistence;
    let logic = fdic_runtime::monitor::Logic::of(&bank.evaluation());
    let file_diags = fdic_compiler::lower::file_diagnostics(ast);

    // The budget of the whole campaign, before any run: every run keeps its
    // bank trace (for the thresholds and the scores), each thread one run's
    // trajectories while it runs.
    if let Err(c) = check_budget(&prepared, runs, err) {
        return c;
    }
    let campaign = run_campaign(ast, &file_diags, &prepared, runs);
    let (jobs, threads, wall) = (&campaign.jobs, campaign.threads, campaign.wall);
    let runs_out = match campaign.results {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(err, "{e}");
            return MODEL_ERROR;
        }
    };
    // Thresholds from the fault-free runs.
    let nres = bank.residuals().len();
    let previous: Vec<f64> = bank.residuals().iter().map(|r| r.threshold).collect();
    let (new_thresholds, peak_theta) =
        match thresholds(&bank, &prepared, jobs, &runs_out, margin, &previous, err) {
            Ok(t) => t,
            Err(c) => return c,
        };
    let outcomes: Vec<Outcome> = runs_out
        .iter()
        .map(|(k, (run, params))| {
            let j = &jobs[*k];
            let tr = run.monitor.as_ref().expect("monitored");
            score(
                tr,
                &prepared[j.scenario].plan.name,
                j.run,
                params.clone(),
                &run.onsets,
                &new_thresholds,
                &logic,
            )
        })
        .collect();
    let fault_free: Vec<String> = prepared
        .iter()
        .filter(|p| p.plan.faults.is_empty())
        .map(|p| p.plan.name.clone())
        .collect();
    let fault_free_false_alarms = outcomes
        .iter()
        .filter(|o| o.faults.is_empty() && o.false_alarm)
        .count();
    let fault_cases = fault_rows(&prepared, &outcomes, nres);
    let rep = Report {
        bank: bank.name().to_string(),
        residuals: bank.residuals().iter().map(|r| r.name.clone()).collect(),
        faults: bank.faults().to_vec(),
        signature: bank
            .residuals()
            .iter()
            .map(|r| r.signature.clone())
            .collect(),
        margin,
        persistence,
        runs_per_scenario: runs,
        fault_free,
        peak_theta,
        thresholds: new_thresholds.clone(),
        previous_thresholds: previous,
        fault_free_false_alarms,
        fault_cases,
        outcomes,
        threads,
        wall_seconds: wall,
        runs_per_second: jobs.len() as f64 / wall.max(1e-9),
    };
    if let Some(page_path) = html {
        let json = serde_json::to_value(&rep).expect("report serializes");
        let figures = nominal_figures(&prepared, jobs, &runs_out, &new_thresholds);
        let page = crate::validate_page::page(&json, &figures);
        let target = std::path::Path::new(page_path);
        if let Err(e) =
            crate::output::write_all_or_none(&[(target, page)], &[std::path::Path::new(path)])
        {
            let _ = writeln!(err, "error: {e}");
            return crate::IO_ERROR;
        }
    }
    if write_thresholds {
        if let Err(c) = write_back(path, spec, &new_thresholds, err) {
            return c;
        }
    }
    let text = match format {
        Format::Json => serde_json::to_string_pretty(&rep).expect("report serializes") + "\n",
        Format::Text => render(&rep, write_thresholds.then_some(path)),
    };
    if out.write_all(text.as_bytes()).is_err() {
        return USAGE;
    }
    let bad = rep.fault_free_false_alarms > 0
        || rep
            .fault_cases
            .iter()
            .any(|f| f.missed > 0 || f.false_alarms > 0 || f.wrong_isolations > 0);
    if bad {
        MODEL_ERROR
    } else {
        OK
    }
}

/// The arguments' ranges (before anything is read or run).
fn check_arguments(
    runs: usize,
    margin: f64,
    duration: Option<f64>,
    err: &mut dyn Write,
) -> Result<(), i32> {
    if runs == 0
        || !(margin.is_finite() && margin > 0.0)
        || duration.is_some_and(|d| !(d.is_finite() && d > 0.0))
    {
        let _ = writeln!(
            err,
            "error: `--runs` must be at least 1, `--margin` and `--duration` positive\n  help: e.g. `--runs 100 --margin 1.5`"
        );
        return Err(USAGE);
    }
    if !(MARGIN_RANGE.0..=MARGIN_RANGE.1).contains(&margin) {
        let _ = writeln!(
            err,
            "error: `--margin {margin:e}` is outside {:e} to {:e}: the thresholds would be {} the largest fault-free evaluation θ\n  help: margins are a small factor above 1, e.g. `--margin 1.5` (nothing was run or written)",
            MARGIN_RANGE.0,
            MARGIN_RANGE.1,
            if margin > 1.0 { "many decades above" } else { "many decades below" }
        );
        return Err(USAGE);
    }
    Ok(())
}

/// The scenarios monitored by `spec`, ready to run (shortened to
/// `duration`); at least one of them fault-free (the thresholds come from
/// those).
fn monitored_scenarios(
    front: &Front,
    spec: &str,
    duration: Option<f64>,
    err: &mut dyn Write,
) -> Result<Vec<crate::prepared::Prepared>, i32> {
    let ast = front.file();
    let names: Vec<String> = ast
        .scenarios
        .iter()
        .filter(|s| monitors(ast, s, spec))
        .map(|s| s.name.name.clone())
        .collect();
    if names.is_empty() {
        let _ = writeln!(
            err,
            "error: no scenario monitors `{spec}`\n  help: add `monitor {spec};` to a fault-free scenario and to fault scenarios (`fault f = bias(...) at T;`)"
        );
        return Err(MODEL_ERROR);
    }
    let mut prepared = Vec::new();
    let (session, id) = front.session();
    for n in &names {
        match prepare(session, id, n, err) {
            Ok(mut p) if p.plan.monitor.as_deref() == Some(spec) => {
                let written = p.plan.duration;
                if let Some(d) = duration {
                    if let Err(e) = p.set_duration(d) {
                        let _ = writeln!(err, "error: `--duration {d}`: {e}");
                        return Err(USAGE);
                    }
                }
                prepared.push((p, written))
            }
            Ok(_) => {}
            Err(c) => return Err(c),
        }
    }
    for w in coverage_warnings(&prepared) {
        let _ = writeln!(err, "warning: {w}");
    }
    let prepared: Vec<crate::prepared::Prepared> = prepared.into_iter().map(|(p, _)| p).collect();
    if !prepared.iter().any(|p| p.plan.faults.is_empty()) {
        let _ = writeln!(
            err,
            "error: every scenario monitored by `{spec}` injects a fault: the thresholds come from fault-free runs\n  help: add a scenario without `fault` statements (it may `extends` a fault scenario's base)"
        );
        return Err(MODEL_ERROR);
    }
    Ok(prepared)
}

/// Where the thresholds (learned on the fault-free runs) do not cover a
/// scenario they judge: a fault scenario whose known inputs no fault-free
/// scenario runs (the thresholds never saw its manoeuvre), or that lasts
/// longer than every fault-free run of its inputs; and a fault-free
/// scenario `--duration` shortens (the thresholds cover only its first
/// part). `prepared`: each scenario with its written duration.
fn coverage_warnings(prepared: &[(crate::prepared::Prepared, f64)]) -> Vec<String> {
    use fdic_compiler::pipeline::fmt_num;
    let profile = |p: &crate::prepared::Prepared| {
        let mut v: Vec<(String, String)> = p
            .plan
            .inputs
            .iter()
            .map(|(n, _, f)| (n.clone(), format!("{f:?}")))
            .collect();
        v.sort();
        v
    };
    let free: Vec<&(crate::prepared::Prepared, f64)> = prepared
        .iter()
        .filter(|(p, _)| p.plan.faults.is_empty())
        .collect();
    let mut out = Vec::new();
    for (q, written) in &free {
        if q.plan.duration < *written {
            out.push(format!(
                "`--duration {}` runs the first {} s of the fault-free scenario `{}` ({} s written): the thresholds cover only that part of its manoeuvre",
                fmt_num(q.plan.duration),
                fmt_num(q.plan.duration),
                q.plan.name,
                fmt_num(*written)
            ));
        }
    }
    for (p, _) in prepared.iter().filter(|(p, _)| !p.plan.faults.is_empty()) {
        let mine = profile(p);
        let longest = free
            .iter()
            .filter(|(q, _)| profile(q) == mine)
            .map(|(q, _)| q.plan.duration)
            .fold(None, |a: Option<f64>, d| Some(a.map_or(d, |a| a.max(d))));
        match longest {
            None => out.push(format!(
                "no fault-free scenario runs the known inputs of `{}`: the thresholds were learned on other manoeuvres (a false alarm or a miss in it may be theirs); a fault-free scenario with its inputs covers it",
                p.plan.name
            )),
            Some(d) if d < p.plan.duration => out.push(format!(
                "`{}` lasts {} s, the fault-free runs of its inputs {} s: the thresholds do not cover its last {} s",
                p.plan.name,
                fmt_num(p.plan.duration),
                fmt_num(d),
                fmt_num(p.plan.duration - d)
            )),
            Some(_) => {}
        }
    }
    out
}

/// The campaign's size within [`MAX_RUNS`] per scenario and its traces
/// within the memory budget, before any run: every run keeps its bank
/// trace (for the thresholds and the scores), each thread one run's
/// trajectories while it runs.
fn check_budget(
    prepared: &[crate::prepared::Prepared],
    runs: usize,
    err: &mut dyn Write,
) -> Result<(), i32> {
    if runs > MAX_RUNS {
        let _ = writeln!(
            err,
            "error: `--runs {runs}` is more than {MAX_RUNS} runs per scenario\n  help: Monte Carlo estimates settle long before that; e.g. `--runs 1000`"
        );
        return Err(USAGE);
    }
    let mut kept = 0.0;
    let mut largest: f64 = 0.0;
    for p in prepared {
        if let Some(e) = fdic_runtime::simulate::uninjected(&p.plan) {
            let _ = writeln!(
                err,
                "error: scenario `{}`: {e}, and its detection cannot be scored\n  help: a `--duration` beyond the onset, or an earlier onset",
                p.plan.name
            );
            return Err(USAGE);
        }
        match fdic_runtime::simulate::Budget::of(&p.model, &p.plan, p.bank.as_ref()) {
            Ok(b) => {
                kept += runs as f64 * b.trace_bytes;
                largest = largest.max(b.bytes);
            }
            Err(e) => {
                let _ = writeln!(err, "error: scenario `{}`: {e}", p.plan.name);
                return Err(USAGE);
            }
        }
    }
    let threads_max = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let total = kept + threads_max * largest;
    if total > fdic_runtime::simulate::MEMORY_BUDGET {
        let _ = writeln!(
            err,
            "error: {} run(s) of {} scenario(s) would keep {} of traces, more than the memory budget of {}\n  help: fewer `--runs`, a shorter `--duration`, or fewer scenarios monitoring the bank",
            runs,
            prepared.len(),
            fdic_runtime::simulate::bytes_text(total),
            fdic_runtime::simulate::bytes_text(fdic_runtime::simulate::MEMORY_BUDGET)
        );
        return Err(USAGE);
    }
    Ok(())
}

/// A campaign run: the jobs, the threads that ran them, the wall time, and
/// every run (in job order) or the first that failed.
struct Campaign {
    jobs: Vec<Job>,
    threads: usize,
    wall: f64,
    results: Result<Vec<DoneRun>, String>,
}

/// Every scenario `runs` times (run 0 nominal), on as many threads as the
/// machine has, with a progress line on a terminal.
fn run_campaign(
    ast: &fdic_grammar::ast::File,
    file_diags: &[fdic_grammar::Diagnostic],
    prepared: &[crate::prepared::Prepared],
    runs: usize,
) -> Campaign {
    let jobs: Vec<Job> = (0..prepared.len())
        .flat_map(|s| {
            (0..runs).map(move |r| Job {
                scenario: s,
                run: r,
            })
        })
        .collect();
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, JobResult)>> = Mutex::new(Vec::new());
    let progress = std::io::stderr().is_terminal();
    let clock = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(k) else { break };
                let p = &prepared[job.scenario];
                let r = run_job(ast, file_diags, p, job.run);
                results
                    .lock()
                    .expect("no panics while holding the lock")
                    .push((k, r));
                let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                if progress {
                    eprint!("\rvalidating: {d}/{} runs", jobs.len());
                }
            });
        }
    });
    if progress {
        eprintln!();
    }
    let wall = clock.elapsed().as_secs_f64();
    let mut results = results.into_inner().expect("threads joined");
    results.sort_by_key(|(k, _)| *k);
    let mut runs_out = Vec::new();
    let mut failed = None;
    for (k, r) in results {
        match r {
            Ok(v) => runs_out.push((k, v)),
            Err(e) => {
                let j = &jobs[k];
                failed = Some(format!(
                    "error: scenario `{}`, run {}: {e}",
                    prepared[j.scenario].plan.name, j.run
                ));
                break;
            }
        }
    }
    Campaign {
        results: failed.map_or(Ok(runs_out), Err),
        jobs,
        threads,
        wall,
    }
}

/// The new thresholds (the margin times each residual's largest fault-free
/// θ; a residual no fault-free run excites keeps its previous one) and
/// those peaks; a threshold that is not a finite positive number is an
/// error.
fn thresholds(
    bank: &fdic_compiler::bank::FilterBank,
    prepared: &[crate::prepared::Prepared],
    jobs: &[Job],
    runs_out: &[DoneRun],
    margin: f64,
    previous: &[f64],
    err: &mut dyn Write,
) -> Result<(Vec<f64>, Vec<f64>), i32> {
    let nres = bank.residuals().len();
    let fault_free_peaks: Vec<Vec<f64>> = runs_out
        .iter()
        .filter(|(k, _)| prepared[jobs[*k].scenario].plan.faults.is_empty())
        .map(|(_, (run, _))| {
            let tr = run.monitor.as_ref().expect("monitored");
            (0..nres)
                .map(|i| tr.peak_theta(i, 0.0, f64::INFINITY))
                .collect()
        })
        .collect();
    let new_thresholds: Vec<f64> = thresholds_from(&fault_free_peaks, margin)
        .into_iter()
        .zip(previous)
        .map(|(t, p)| t.unwrap_or(*p))
        .collect();
    for (i, t) in new_thresholds.iter().enumerate() {
        if !(t.is_finite() && *t >= f64::MIN_POSITIVE) {
            let peak = fault_free_peaks.iter().map(|p| p[i]).fold(0.0, f64::max);
            let _ = writeln!(
                err,
                "error: `--margin {margin:e}` gives residual {} the threshold {t:e} (its largest fault-free θ is {peak:e}): a threshold is a finite positive number\n  help: margins are a small factor above 1, e.g. `--margin 1.5` (nothing was written)",
                bank.residuals()[i].name
            );
            return Err(USAGE);
        }
    }
    let peak_theta: Vec<f64> = (0..nres)
        .map(|i| fault_free_peaks.iter().map(|p| p[i]).fold(0.0, f64::max))
        .collect();
    Ok((new_thresholds, peak_theta))
}

/// Each scenario's nominal run (run 0) for the HTML page: the evaluation θ
/// of every residual against its new threshold, with the fault onsets.
fn nominal_figures(
    prepared: &[crate::prepared::Prepared],
    jobs: &[Job],
    runs_out: &[DoneRun],
    thresholds: &[f64],
) -> Vec<(String, crate::plot::Figure)> {
    use crate::plot::Figure;
    runs_out
        .iter()
        .filter(|(k, _)| jobs[*k].run == 0)
        .map(|(k, (run, _))| {
            let name = &prepared[jobs[*k].scenario].plan.name;
            let tr = run.monitor.as_ref().expect("monitored");
            let panels = tr
                .residuals
                .iter()
                .enumerate()
                .map(|(i, r)| crate::simulate::evaluation_panel(r, &tr.theta[i], thresholds[i]))
                .collect();
            let fig = Figure {
                title: format!("scenario {name}, nominal run"),
                time: tr.time.clone(),
                panels,
                markers: run
                    .onsets
                    .iter()
                    .map(|(f, t)| (format!("{f} onset"), *t))
                    .collect(),
            };
            (format!("scenario `{name}` (nominal run)"), fig)
        })
        .collect()
}

/// Per fault scenario: detections, isolations, misses, false alarms, wrong
/// isolations, their times, which residuals fired, the final answers.
fn fault_rows(
    prepared: &[crate::prepared::Prepared],
    outcomes: &[Outcome],
    nres: usize,
) -> Vec<FaultRow> {
    let mut fault_cases = Vec::new();
    for p in prepared.iter().filter(|p| !p.plan.faults.is_empty()) {
        let os: Vec<&Outcome> = outcomes
            .iter()
            .filter(|o| o.scenario == p.plan.name)
            .collect();
        let det: Vec<f64> = os.iter().filter_map(|o| o.detection_time).collect();
        let iso: Vec<f64> = os.iter().filter_map(|o| o.isolation_time).collect();
        fault_cases.push(FaultRow {
            scenario: p.plan.name.clone(),
            faults: p.plan.faults.iter().map(|f| f.fault.clone()).collect(),
            runs: os.len(),
            detected: det.len(),
            isolated: iso.len(),
            missed: os.len() - det.len(),
            false_alarms: os.iter().filter(|o| o.false_alarm).count(),
            wrong_isolations: os.iter().filter(|o| o.wrong_isolation).count(),
            detection_time: spread(&det),
            isolation_time: spread(&iso),
            residual_fired: (0..nres)
                .map(|i| {
                    let t: Vec<f64> = os.iter().filter_map(|o| o.fired_after[i]).collect();
                    (t.len(), spread(&t).map(|s| s.median))
                })
                .collect(),
            expected_pattern: os.first().and_then(|o| o.expected_pattern.clone()),
            answers: {
                let mut a: Vec<(String, usize)> = Vec::new();
                for o in &os {
                    match a.iter_mut().find(|(d, _)| *d == o.final_decision) {
                        Some((_, n)) => *n += 1,
                        None => a.push((o.final_decision.clone(), 1)),
                    }
                }
                a
            },
        });
    }
    fault_cases
}

/// The new thresholds written into the specification in the model file,
/// re-read under a lock (another run may have rewritten another
/// specification's thresholds in the same file meanwhile).
fn write_back(path: &str, spec: &str, thresholds: &[f64], err: &mut dyn Write) -> Result<(), i32> {
    // Re-read under a lock: another run may have rewritten another
    // specification's thresholds in the same file meanwhile.
    let edited = crate::output::edit_locked(std::path::Path::new(path), |now| {
        let ast = fdic_grammar::parse(now).map_err(|d| {
            format!(
                "`{path}` changed while validating and no longer parses: {}",
                d.message
            )
        })?;
        rewrite_thresholds(now, &ast, spec, thresholds)
    });
    if let Err(e) = edited {
        let _ = writeln!(err, "error: {e}");
        return Err(USAGE);
    }
    Ok(())
}

/// Whether a scenario (or a base it extends) says `monitor SPEC;` last.
fn monitors(ast: &fdic_grammar::ast::File, sc: &fdic_grammar::ast::Scenario, spec: &str) -> bool {
    use fdic_grammar::ast::ScenarioItemKind as K;
    let mut cur = Some(sc);
    let mut seen = Vec::new();
    while let Some(s) = cur {
        if seen.contains(&s.name.name) {
            return false;
        }
        seen.push(s.name.name.clone());
        if let Some(m) = s.items.iter().rev().find_map(|i| match &i.kind {
            K::Monitor(m) => Some(m.name.clone()),
            _ => None,
        }) {
            return m == spec;
        }
        cur = s.items.iter().find_map(|i| match &i.kind {
            K::Extends(b) => ast.scenario(&b.name),
            _ => None,
        });
    }
    false
}

/// Run `run` of a prepared scenario: run 0 nominal; others with the
/// parameters drawn uniformly in the scenario's ranges and their own noise.
fn run_job(
    ast: &fdic_grammar::ast::File,
    file_diags: &[fdic_grammar::Diagnostic],
    p: &crate::prepared::Prepared,
    run: usize,
) -> JobResult {
    let seed = p.plan.seed.wrapping_add(run as u64);
    // Only the bank's trace is scored: the trajectories are let go.
    let lean = |mut r: simulate::Run| {
        r.columns = Vec::new();
        r.final_state = Vec::new();
        r
    };
    if run == 0 || p.plan.uncertain.is_empty() {
        return p.run(seed).map(|r| (lean(r), vec![]));
    }
    let mut rng = Rng::new(seed.wrapping_mul(0x2545_F491_4F6C_DD1D));
    let params: Vec<(String, f64)> = p
        .plan
        .uncertain
        .iter()
        .map(|u| (u.parameter.clone(), u.lo + (u.hi - u.lo) * rng.uniform()))
        .collect();
    let map = params.iter().cloned().collect();
    let mut m = fdic_compiler::lower::lower_with_parameters(ast, &p.plan.model, file_diags, &map)
        .map_err(|ds| {
        ds.first()
            .map_or("lowering failed".to_string(), |d| d.message.clone())
    })?;
    let compiled = CompiledModel::new(&m)?;
    let start = simulate::starting_point(&mut m, &p.plan)?;
    simulate::run(&m, &compiled, &p.plan, &start, p.bank.as_ref(), seed).map(|r| (lean(r), params))
}

fn opt_time(t: Option<f64>) -> String {
    t.map_or("-".to_string(), |t| format!("{t:.3}"))
}

fn render(r: &Report, wrote: Option<&str>) -> String {
    let mut s = format!(
        "validation of bank `{}` ({} residuals over {}), {} run(s) per scenario\n",
        r.bank,
        r.residuals.len(),
        r.faults.join(", "),
        r.runs_per_scenario
    );
    s.push_str(&format!(
        "thresholds on the evaluation θ: {} × the largest θ over the fault-free runs ({}), persistence {}\n",
        fmt_num(r.margin),
        r.fault_free.join(", "),
        r.persistence
    ));
    s.push_str("  residual  signature          fault-free peak θ  threshold    was\n");
    for i in 0..r.residuals.len() {
        let sig: Vec<&str> = r
            .faults
            .iter()
            .zip(&r.signature[i])
            .filter(|(_, &on)| on)
            .map(|(f, _)| f.as_str())
            .collect();
        s.push_str(&format!(
            "  {:<9} {:<18} {:<18} {:<12} {}\n",
            r.residuals[i],
            sig.join(", "),
            fmt_num(r.peak_theta[i]),
            fmt_num(r.thresholds[i]),
            fmt_num(r.previous_thresholds[i])
        ));
    }
    s.push_str(&format!(
        "fault-free runs with a false alarm: {}\n",
        r.fault_free_false_alarms
    ));
    s.push_str("fault scenarios (times after the onset, s: min / median / max):\n");
    s.push_str("  scenario            fault   runs  detected  isolated  missed  false alarms  wrong isolations  detection             isolation\n");
    for f in &r.fault_cases {
        let sp = |x: &Option<Spread>| {
            x.as_ref().map_or("-".to_string(), |x| {
                format!("{:.3} / {:.3} / {:.3}", x.min, x.median, x.max)
            })
        };
        s.push_str(&format!(
            "  {:<19} {:<7} {:<5} {:<9} {:<9} {:<7} {:<13} {:<17} {:<21} {}\n",
            f.scenario,
            f.faults.join("+"),
            f.runs,
            f.detected,
            f.isolated,
            f.missed,
            f.false_alarms,
            f.wrong_isolations,
            sp(&f.detection_time),
            sp(&f.isolation_time)
        ));
    }
    for f in r
        .fault_cases
        .iter()
        .filter(|f| f.expected_pattern.is_some())
    {
        let must: Vec<&str> = r
            .residuals
            .iter()
            .zip(f.expected_pattern.as_deref().unwrap_or_default())
            .filter(|(_, &on)| on)
            .map(|(n, _)| n.as_str())
            .collect();
        s.push_str(&format!(
            "  {} ({} at once): {} must fire together, as they did in {} of {} run(s) (isolated above); the isolation logic answers {}\n",
            f.scenario,
            f.faults.join("+"),
            must.join(", "),
            f.isolated,
            f.runs,
            f.answers
                .iter()
                .map(|(d, n)| format!("`{d}` ({n} run(s))"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s.push_str("per fault and residual: runs in which the residual fired after the onset (median first firing, s)\n");
    s.push_str(&format!(
        "  {:<19} {}\n",
        "scenario",
        r.residuals
            .iter()
            .map(|n| format!("{n:<16}"))
            .collect::<String>()
    ));
    for f in &r.fault_cases {
        s.push_str(&format!(
            "  {:<19} {}\n",
            f.scenario,
            f.residual_fired
                .iter()
                .map(|(n, t)| format!("{:<16}", format!("{n} ({})", opt_time(*t))))
                .collect::<String>()
        ));
    }
    s.push_str(&format!(
        "{} runs in {:.1} s on {} thread(s): {:.2} runs/s\n",
        r.outcomes.len(),
        r.wall_seconds,
        r.threads,
        r.runs_per_second
    ));
    if let Some(p) = wrote {
        s.push_str(&format!("wrote the thresholds into `{p}`\n"));
    } else {
        s.push_str(&format!(
            "for `fdic compile`: threshold {};\n",
            r.thresholds
                .iter()
                .map(|t| format!("{t:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s
}

/// The source with the specification's `threshold` statement replaced (or
/// added before its closing brace).
fn rewrite_thresholds(
    src: &str,
    ast: &fdic_grammar::ast::File,
    spec: &str,
    t: &[f64],
) -> Result<String, String> {
    let sp = ast
        .spec(spec)
        .ok_or_else(|| format!("no specification `{spec}`"))?;
    let stmt = format!(
        "threshold {};",
        t.iter()
            .map(|v| format!("{v:e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let existing = sp
        .items
        .iter()
        .find(|i| matches!(i.kind, fdic_grammar::ast::FdiItemKind::Threshold(_)));
    let out = match existing {
        Some(i) => format!("{}{}{}", &src[..i.span.start], stmt, &src[i.span.end..]),
        None => {
            let close = src[..sp.span.end]
                .rfind('}')
                .ok_or("the specification has no closing brace")?;
            format!("{}    {stmt}\n{}", &src[..close], &src[close..])
        }
    };
    // The rewritten file must still parse and name the same specification.
    let check = fdic_grammar::parse(&out)
        .map_err(|d| format!("rewriting the thresholds broke the file: {}", d.message))?;
    let Some(sp) = check.spec(spec) else {
        return Err("rewriting the thresholds lost the specification".into());
    };
    // ... and read back the very numbers written.
    let back: Vec<f64> = sp
        .items
        .iter()
        .find_map(|i| match &i.kind {
            fdic_grammar::ast::FdiItemKind::Threshold(es) => Some(
                es.iter()
                    .filter_map(|e| match e.kind {
                        fdic_grammar::ast::ExprKind::Number { value, unit: None } => Some(value),
                        _ => None,
                    })
                    .collect(),
            ),
            _ => None,
        })
        .unwrap_or_default();
    if back != t {
        return Err(format!(
            "the thresholds written would read back as {back:?}, not {t:?} (nothing was written)"
        ));
    }
    Ok(out)
}
