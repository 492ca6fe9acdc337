//! Inputs that used to crash or mislead: each must give a coded diagnostic
//! and a non-zero exit, never a panic.

mod common;
use common::run;

fn temp(name: &str, src: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("fdic-robust-{name}-{}.ema", std::process::id()));
    std::fs::write(&p, src).unwrap();
    p
}

/// A Jacobian entry that is infinite or NaN at the point (sqrt at 0, atan2
/// at the origin), or met by Newton's method on the way to a trim: error
/// E0401 on the equation, for every command that linearizes.
#[test]
fn non_differentiable_points_are_diagnosed() {
    let cases = [
        (
            "sqrt",
            "model A { state x, v; input u : control; input f : fault; output y1 = x; output y2 = v; der(x) = -sqrt(x) + u; der(v) = -v + f; }\nfdi S for A { }\n",
            "is not finite at operating point `zero`",
        ),
        (
            "atan2",
            "model A { state x, v; input u : control; output y = x; der(x) = -atan2(x, v) + u; der(v) = -v; }\n",
            "is not finite at operating point `zero`",
        ),
        (
            "trim",
            "model A { state x; output y = x; der(x) = sqrt(x) + 1; trim t { } }\n",
            "not differentiable at an iterate of `t`",
        ),
    ];
    for (name, src, needle) in cases {
        let p = temp(name, src);
        let path = p.to_str().unwrap();
        let mut cmds = vec![
            vec!["inspect", "--model", "A", path],
            vec!["linearize", "--model", "A", path],
        ];
        if src.contains("fdi ") {
            cmds.push(vec!["analyze", path]);
        }
        for cmd in cmds {
            let (code, _, err) = run(&cmd);
            assert_eq!(code, 1, "{name} {cmd:?}: {err}");
            assert!(
                err.contains("E0401") && err.contains(needle),
                "{name} {cmd:?}: {err}"
            );
        }
    }
}

/// A report that cannot be written (a full disk) is an I/O error, exit 2,
/// with a message; not a silent success.
#[test]
fn write_errors_on_standard_output_are_reported() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // not a Linux machine
    };
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fdic"))
        .args([
            "analyze",
            "models/ema.ema",
            "--spec",
            "Paper",
            "--format",
            "json",
        ])
        .stdout(full)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot write the output"), "{err}");
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("fdic-robust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `fdic synthesize`: every file whole, never through a planted symlink,
/// both files of a run carrying its identifier even under concurrent runs,
/// and a re-run without any verified filter leaving the last bank alone.
#[test]
fn synthesize_writes_whole_files_and_keeps_a_good_bank() {
    let dir = temp_dir("synth");
    let d = dir.to_str().unwrap();
    // A symlink where the old fixed temporary name was: not followed.
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "keep me").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&victim, dir.join("Paper.tmp~")).unwrap();
    // Concurrent runs into one folder.
    let handles: Vec<_> = (0..6)
        .map(|_| {
            let d = d.to_string();
            std::thread::spawn(move || {
                run(&[
                    "synthesize",
                    "models/ema.ema",
                    "--spec",
                    "Paper",
                    "--out",
                    &d,
                ])
                .0
            })
        })
        .collect();
    for h in handles {
        assert_eq!(h.join().unwrap(), 0);
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("Paper.json")).unwrap()).unwrap();
    assert_eq!(json["schema"], "fdic.synthesis/1");
    let id = json["run"].as_str().unwrap().to_string();
    let script = std::fs::read_to_string(dir.join("Paper.m")).unwrap();
    assert!(script.starts_with("% run "), "{script}");
    assert!(script.contains("dss("));
    // No temporary file left behind.
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    // A sequential run: the pair carries one identifier.
    assert_eq!(
        run(&[
            "synthesize",
            "models/ema.ema",
            "--spec",
            "Paper",
            "--out",
            d
        ])
        .0,
        0
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("Paper.json")).unwrap()).unwrap();
    let id2 = json["run"].as_str().unwrap();
    assert!(std::fs::read_to_string(dir.join("Paper.m"))
        .unwrap()
        .starts_with(&format!("% run {id2}\n")));
    assert_eq!(id, id2, "the same inputs give the same run identifier");
    // A specification of that name whose every row fails: exit 1, the bank
    // on disk untouched.
    let before = std::fs::read_to_string(dir.join("Paper.json")).unwrap();
    let failing = temp(
        "failing",
        "transfer P (s) { input u : control; input d : disturbance; input f : fault; output y; G = [1/(s+1), 1/(s+2), 1/(s+2)]; }\nfdi Paper for P { signature [1]; }\n",
    );
    let (code, _, err) = run(&[
        "synthesize",
        failing.to_str().unwrap(),
        "--spec",
        "Paper",
        "--out",
        d,
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("left as they were"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("Paper.json")).unwrap(),
        before
    );
}

/// Values that used to fold to garbage or be accepted: each is a coded error.
#[test]
fn out_of_domain_values_are_errors() {
    let plant =
        "transfer P (s) { input u : control; input f : fault; output y; G = [1/(s+1), 1]; }\n";
    let cases = [
        ("model M { parameter k = 0/0; state x; input u : control; output y = x; der(x) = -k*x + u; }\n", "E0401", "parameter `k` is not finite (NaN)"),
        ("model M { parameter k = 1/0; state x; input u : control; output y = x; der(x) = -k*x + u; }\n", "E0401", "parameter `k` is not finite (inf)"),
        ("model M { state x; input u : control; output y = x; der(x) = -x + sat(u, 1, -1); }\n", "E0507", "lower limit 1 above its upper limit -1"),
        ("model M { state x; input u : control; output y = x; der(x) = -x + deadzone(u, -1); }\n", "E0507", "negative width"),
        (&format!("{plant}fdi S for P {{ signature [1]; poles -1e999; }}\n"), "E0601", "not finite"),
        (&format!("{plant}fdi S for P {{ signature [1]; reduce balanced tol -1; }}\n"), "E0601", "in (0, 1)"),
        (&format!("{plant}fdi S for P {{ signature [1]; }}\nfdi S for P {{ signature [1]; }}\n"), "E0102", "specification `S` is defined twice"),
    ];
    for (i, (src, code, needle)) in cases.iter().enumerate() {
        let p = temp(&format!("domain{i}"), src);
        let path = p.to_str().unwrap();
        let cmd = if src.contains("fdi ") {
            vec!["analyze", path]
        } else {
            vec!["check", path]
        };
        let (exit, _, err) = run(&cmd);
        assert_eq!(exit, 1, "{src}: {err}");
        assert!(err.contains(code) && err.contains(needle), "{src}: {err}");
    }
}

/// A byte-order mark is not part of the text; an endless or huge input is
/// refused with a message instead of being read until memory runs out.
#[test]
fn input_files_are_read_with_limits() {
    let mut bom = vec![0xef, 0xbb, 0xbf];
    bom.extend_from_slice(
        b"model M { state x; input u : control; output y = x; der(x) = -x + u; }\n",
    );
    let p = std::env::temp_dir().join(format!("fdic-robust-bom-{}.ema", std::process::id()));
    std::fs::write(&p, &bom).unwrap();
    let (code, out, err) = run(&["check", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("0 error(s)"), "{out}");
    if std::path::Path::new("/dev/zero").exists() {
        let (code, _, err) = run(&["check", "/dev/zero"]);
        assert_eq!(code, 2);
        assert!(err.contains("larger than 64 MiB"), "{err}");
    }
}

/// One convention for `analyze`: 0 when every filter verifies, 1 when a row
/// fails or a specification cannot run — and a specification that cannot
/// run does not suppress the reports of the others.
#[test]
fn analyze_exit_codes_and_partial_reports() {
    let src = "transfer P (s) { input u : control; input d : disturbance; input f : fault; output y1, y2; G = [1/(s+1), 1/(s+2), 1; 1/(s+3), 1/(s+2), 0]; }
fdi Good for P { signature [1]; }
fdi Bad for P { signature [1]; faults nope; }
fdi Hidden for P { signature [1]; disturbances d, f; faults f; }
";
    let p = temp("partial", src);
    let path = p.to_str().unwrap();
    let (code, out, err) = run(&["analyze", path, "--spec", "Good", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"verified\""));
    let (code, out, err) = run(&["analyze", path, "--format", "json"]);
    assert_eq!(code, 1, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let specs: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["spec"].as_str().unwrap())
        .collect();
    assert!(specs.contains(&"Good"), "{specs:?}");
    assert!(err.contains("nope"), "{err}");
}

/// `fdic check FILE` as a process (its own stack, as users run it).
fn check_process(name: &str, src: &str) -> (i32, String) {
    let p = temp(name, src);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fdic"))
        .args(["check", p.to_str().unwrap()])
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Deep inputs: past the documented limits a coded diagnostic (E0003),
/// below them a normal result; never a stack overflow.
#[test]
fn deep_inputs_stop_at_documented_limits() {
    // `KEYWORD n0 = first; KEYWORD n1 = n0; ...`: k definitions in a chain.
    let defs = |keyword: &str, n: &str, first: &str, k: usize| -> String {
        (0..k)
            .map(|i| match i {
                0 => format!("{keyword} {n}0 = {first};"),
                _ => format!("{keyword} {n}{i} = {n}{};", i - 1),
            })
            .collect()
    };
    let lets = |k: usize| defs("let", "a", "x", k);
    let params = |k: usize| defs("parameter", "p", "1", k);
    let chain = |k: usize| -> String {
        let mut s = "model M0 { input v; state x; output y = x; der(x) = -x + v; }\n".to_string();
        for i in 1..k {
            s += &format!(
                "model M{i} {{ input v; output y = m.y; instance m = M{}(); m.v = v; }}\n",
                i - 1
            );
        }
        s + &format!(
            "model Top {{ input u : control; output y = t.y; instance t = M{}(); t.v = u; }}\n",
            k - 1
        )
    };
    let fanout = {
        let mut s = "model M0 { input v; state x; output y = x; der(x) = -x + v; }\n".to_string();
        for i in 1..=20 {
            s += &format!("model M{i} {{ input v; output y = a.y + b.y; instance a = M{}(); instance b = M{}(); a.v = v; b.v = v; }}\n", i - 1, i - 1);
        }
        s + "model Top { input u : control; output y = t.y; instance t = M20(); t.v = u; }\n"
    };
    let deep = [
        (
            "parens",
            format!(
                "model M {{ state x; output y = x; der(x) = {}x{}; }}\n",
                "(".repeat(8300),
                ")".repeat(8300)
            ),
            "nested more than 256 levels",
        ),
        (
            "sum",
            format!(
                "model M {{ state x; output y = x; der(x) = {}; }}\n",
                vec!["x"; 17000].join(" + ")
            ),
            "levels deep (the limit is 1000)",
        ),
        (
            "minus",
            format!(
                "model M {{ state x; output y = x; der(x) = {}x; }}\n",
                "-".repeat(17000)
            ),
            "levels deep (the limit is 1000)",
        ),
        (
            "lets",
            format!(
                "model M {{ state x; output y = x; {} der(x) = -a5569; }}\n",
                lets(5570)
            ),
            "definitions refer to each other more than 1000",
        ),
        (
            "params",
            format!(
                "model M {{ {} state x; output y = x; der(x) = -p4865*x; }}\n",
                params(4866)
            ),
            "parameters refer to each other more than 1000",
        ),
        (
            "instances",
            chain(1100),
            "instances nested more than 1000 levels",
        ),
        ("fanout", fanout, "more than 10000 block instances"),
    ];
    for (name, src, needle) in &deep {
        let (code, err) = check_process(name, src);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(
            err.contains("E0003") && err.contains(needle),
            "{name}: {err}"
        );
    }
    let fine = [
        (
            "sum900",
            format!(
                "model M {{ state x; output y = x; der(x) = {}; }}\n",
                vec!["x"; 900].join(" + ")
            ),
        ),
        (
            "lets900",
            format!(
                "model M {{ state x; output y = x; {} der(x) = -a899; }}\n",
                lets(900)
            ),
        ),
        (
            "parens200",
            format!(
                "model M {{ state x; output y = x; der(x) = -{}x{}; }}\n",
                "(".repeat(200),
                ")".repeat(200)
            ),
        ),
        ("instances900", chain(900)),
    ];
    for (name, src) in &fine {
        let (code, err) = check_process(name, src);
        assert_eq!(code, 0, "{name}: {err}");
    }
}

/// Transfer blocks realized from their coefficients: a denominator with
/// coefficients from 1 to 1e15 (a 5th-order Butterworth at 1000 rad/s) is
/// realized in full (frequency scaling); one that no realization from its
/// coefficients reproduces (`(s+1)^42`) is refused with the figure, never
/// turned into the zero system.
#[test]
fn transfer_realizations_reproduce_g_or_are_refused() {
    let inspect = |name: &str, g: &str, inputs: &str| {
        let p = temp(
            name,
            &format!("transfer T (s) {{ input {inputs} : control; output y; G = [ {g} ]; }}\n"),
        );
        let (code, out, err) = run(&[
            "inspect",
            "--model",
            "T",
            p.to_str().unwrap(),
            "--format",
            "json",
        ]);
        (code, out, err)
    };
    let (code, out, err) = inspect(
        "butter",
        "1e15/(s^5 + 3236.1*s^4 + 5.2361e6*s^3 + 5.2361e9*s^2 + 3.2361e12*s + 1e15)",
        "u",
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["inspection"]["order"], 5);
    let dc = v["inspection"]["dc_gain"][0][0].as_f64().unwrap();
    assert!((dc - 1.0).abs() < 1e-9, "{dc}");
    for (name, g, inputs) in [
        ("pow42", "1/(s+1)^42", "u"),
        ("pow40", "1/(s+1)^40, 1/(s+2)", "u1, u2"),
    ] {
        let (code, _, err) = inspect(name, g, inputs);
        assert_eq!(code, 1, "{g}: {err}");
        assert!(
            err.contains("E0502") && err.contains("does not reproduce it"),
            "{g}: {err}"
        );
    }
}

/// Messages an engineer can act on: an asymptote is not an equilibrium, an
/// unclosed comment is named as such, a Greek mu points to the micro sign.
#[test]
fn misleading_results_and_messages() {
    let cases = [
        (
            "exp",
            "model A { state x; input u : control; output y = x; der(x) = exp(x) + u; trim t { u = 0; } }\n",
            vec!["linearize", "--model", "A"],
            "does not converge",
        ),
        (
            "comment",
            "model A { state x; /* never closed\n input u : control; output y = x; der(x) = -x + u; }\n",
            vec!["check"],
            "a `/*` comment is never closed",
        ),
        (
            "mu",
            "model A { parameter k [μm] = 1; state x; input u : control; output y = x; der(x) = -x + u; }\n",
            vec!["check"],
            "the micro prefix is `µ`",
        ),
    ];
    for (name, src, cmd, needle) in cases {
        let p = temp(name, src);
        let mut args = cmd.clone();
        args.push(p.to_str().unwrap());
        let (code, _, err) = run(&args);
        assert_eq!(code, 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
    }
}

/// The Octave/MATLAB script of a discrete-time bank keeps the sample time
/// and names each residual.
#[test]
fn discrete_filters_keep_their_sample_time_in_the_script() {
    let p = temp(
        "discrete",
        "transfer D (z, Ts = 0.1) { input u : control; input f : fault; output y; G = [0.5/(z-0.5), 1]; }\nfdi S for D { signature [1]; }\n",
    );
    let dir = temp_dir("discrete-out");
    let (code, _, err) = run(&[
        "synthesize",
        p.to_str().unwrap(),
        "--spec",
        "S",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let m = std::fs::read_to_string(dir.join("S.m")).unwrap();
    let line = m.lines().find(|l| l.contains("= dss(")).unwrap();
    assert!(line.ends_with(", 1e-1);"), "{line}");
    assert!(m.contains("'outputname', {'r1'}"), "{m}");
    assert!(m.contains("deviations from the operating point"));
}

/// Warnings a designer needs on verified filters: blind to a fault's bias
/// (zero DC gain), a pole far slower than the plant.
#[test]
fn verified_filters_carry_the_warnings_a_designer_needs() {
    let p = temp(
        "warnings",
        "transfer P (s) { input u : control; input f : fault; output y; G = [1/(s+1), s/(s+1)]; }
fdi Blind for P { signature [1]; }
fdi Slow for P { signature [1]; poles -0.0001; }
fdi Fine for P { signature [1]; poles -2; }
",
    );
    let path = p.to_str().unwrap();
    let warnings = |spec: &str| -> Vec<String> {
        let (code, out, err) = run(&["analyze", path, "--spec", spec, "--format", "json"]);
        assert_eq!(code, 0, "{spec}: {err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v[0]["bank"][0]["status"], "verified");
        v[0]["bank"][0]["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_str().unwrap().to_string())
            .collect()
    };
    let blind = warnings("Blind");
    assert!(
        blind
            .iter()
            .any(|w| w.contains("blind to a constant bias") && w.contains("`f`")),
        "{blind:?}"
    );
    let slow = warnings("Slow");
    assert!(
        slow.iter().any(|w| w.contains("slower than the plant")),
        "{slow:?}"
    );
    let (_, text, _) = run(&["analyze", path, "--spec", "Slow"]);
    assert!(text.contains("warning (row 1)"), "{text}");
    // s/(s+1) is blind at DC whatever the poles: only the slow-pole
    // warning depends on them.
    assert!(!warnings("Fine").iter().any(|w| w.contains("slower")));
}

/// Hints that point at the fix: an unknown statement written as an
/// assignment, the unit after the role, the closest function, `--out`
/// naming a file; and `-` reads standard input.
#[test]
fn hints_that_point_at_the_fix() {
    let plant =
        "transfer P (s) { input u : control; input f : fault; output y; G = [1/(s+1), 1]; }\n";
    let cases = [
        (
            format!("{plant}fdi S for P {{ signature [1]; smarg = -0.05; }}\n"),
            "`smarg` is not a statement of an FDI specification",
        ),
        (
            "model A { input U : control [V]; state x; output y = x; der(x) = -x + U; }\n"
                .to_string(),
            "the unit goes before the role",
        ),
        (
            "model A { state x; input u : control; output y = x; der(x) = -x + sgn(u); }\n"
                .to_string(),
            "did you mean `sign`?",
        ),
    ];
    for (i, (src, needle)) in cases.iter().enumerate() {
        let p = temp(&format!("hint{i}"), src);
        let (code, _, err) = run(&["check", p.to_str().unwrap()]);
        assert_ne!(code, 0, "{src}");
        assert!(err.contains(needle), "{src}: {err}");
    }
    let (code, _, err) = run(&[
        "synthesize",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--out",
        "README.md",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("is a file, not a folder"), "{err}");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_fdic"))
        .args(["check", "-"])
        .stdin(std::fs::File::open("models/examples/lecture6.ema").unwrap())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 error(s)"));
}

/// Many errors on one long line: the first 100 shown, each with an excerpt
/// of the line, the rest counted; no quadratic time (20,000 errors used to
/// take 81 s and print 46 MB).
#[test]
fn many_diagnostics_are_capped_and_excerpted() {
    let lets: Vec<String> = (0..3000).map(|i| format!("let a{i} = nope{i};")).collect();
    let src = format!(
        "// first line\nmodel M {{ state x; output y = x; der(x) = -x; {} }}\n",
        lets.join(" ")
    );
    let p = temp("many", &src);
    let (code, _, err) = run(&["check", p.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert_eq!(
        err.matches("[E0101]").count(),
        100,
        "{}",
        &err[..2000.min(err.len())]
    );
    assert!(err.contains("... and 2900 more diagnostic(s)"));
    assert!(err.contains(":2:"), "positions keep their line");
    assert!(err.len() < 200_000, "{} bytes", err.len());
}

/// JSON never turns a non-finite number into a silent `null`: a static
/// filter's largest pole real part (it has none) is `"-inf"`.
#[test]
fn non_finite_numbers_are_flagged_in_json() {
    let (code, out, err) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let row3 = &v[0]["bank"][2];
    assert_eq!(row3["order"], 0);
    let stability = row3["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "stability")
        .unwrap();
    assert_eq!(stability["value"], "-inf");
    // No check value or limit anywhere is null.
    for f in v[0]["bank"].as_array().unwrap() {
        for c in f["checks"].as_array().unwrap() {
            assert!(!c["value"].is_null() && !c["limit"].is_null(), "{c}");
        }
    }
}

/// `check` and `analyze` count the same way: dynamic states and algebraic
/// variables (the full EMA model: 9 and 11), not "20 states" in one of them.
#[test]
fn state_counts_agree_between_check_and_analyze() {
    let (_, check, _) = run(&["check", "models/ema.ema"]);
    assert!(
        check.contains("EmaSynthesis: continuous, 9 states, 11 algebraic variables"),
        "{check}"
    );
    let (code, text, err) = run(&["analyze", "models/ema.ema", "--spec", "PaperFullDamped"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("model: 9 states and 11 algebraic variables;"),
        "{text}"
    );
    let (_, json, _) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "PaperFullDamped",
        "--format",
        "json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        (v[0]["states"].as_u64(), v[0]["dynamic_states"].as_u64()),
        (Some(20), Some(9))
    );
}

/// The report says where it linearized: the trim `held` of the paper's
/// model solves M_L3 = −17.34 N·m with the current at 25 A (the values the
/// issue's reviewers read off the trim), in declared units.
#[test]
fn reports_show_the_operating_point() {
    let (code, text, err) = run(&["analyze", "models/ema.ema", "--spec", "Paper"]);
    assert_eq!(code, 0, "{err}");
    let line = text
        .lines()
        .find(|l| l.starts_with("operating point `held`"))
        .unwrap();
    for needle in ["U = 3 [V]", "M_L3 = -17.344444 [N*m]", "y_I = 25 [A]"] {
        assert!(line.contains(needle), "{line}");
    }
    let (_, json, _) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--format",
        "json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let u = v[0]["point_inputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["name"] == "U")
        .unwrap();
    assert_eq!(
        (u["value"].as_f64(), u["unit"].as_str()),
        (Some(3.0), Some("V"))
    );
}

/// Figures for people: every check with its figure, its limit and its
/// verdict; integers as integers, small numbers in scientific notation.
#[test]
fn report_figures_are_readable() {
    let (code, text, err) = run(&["analyze", "models/ema.ema", "--spec", "Paper"]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("DC gains 1, 0, 0;"), "{text}");
    assert!(text.contains("(ok, limit 1.0e-8)"), "{text}");
    assert!(text.contains("order 0 (ok, limit 0)"), "{text}");
    assert!(!text.contains("1.0e0"), "{text}");
}

/// A sparse ring of `n` states: `der(x_i) = -2 x_i + sin(x_{i-1})`.
fn ring(n: usize) -> String {
    let mut s = String::from("model Ring {\n    input u : control;\n    state ");
    s.push_str(
        &(0..n)
            .map(|i| format!("x{i}"))
            .collect::<Vec<_>>()
            .join(", "),
    );
    s.push_str(";\n    output y = x0;\n");
    for i in 0..n {
        let prev = (i + n - 1) % n;
        let u = if i == 0 { " + u" } else { "" };
        s.push_str(&format!("    der(x{i}) = -2*x{i} + sin(x{prev}){u};\n"));
    }
    s.push_str("}\n");
    s
}

/// A 3,000-state sparse model linearizes with its matrices listed by
/// nonzeros in text (it was 119 MB of dense tables, 13 s and 1 GB), the
/// rank of its E counted without an SVD; the JSON (dense by its schema)
/// of a 300-state ring has every row.
#[test]
fn a_large_sparse_model_linearizes_compactly() {
    let path = temp("ring3000.ema", &ring(3000));
    let (code, out, err) = run(&["linearize", path.to_str().unwrap(), "--model", "Ring"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.len() < 1 << 20, "{} bytes of text", out.len());
    assert!(
        out.contains("A (3000x3000, 6000 nonzero entries, by row):"),
        "{}",
        &out[..500.min(out.len())]
    );
    assert!(out.contains("3000 dynamic = rank E"));
    assert!(out.contains("  eq1: x0 -2, x2999 1\n"));
    let path = temp("ring300.ema", &ring(300));
    let (code, out, _) = run(&[
        "linearize",
        path.to_str().unwrap(),
        "--model",
        "Ring",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["rank_E"], 300);
    assert_eq!(v["system"]["A"].as_array().unwrap().len(), 300);
}
