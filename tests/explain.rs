//! The error-code catalogue (`fdic explain`): every code has an entry, and
//! every entry's example, run with its command, reports that code.

use fdic_grammar::explain::{explain, Reported};
use fdic_grammar::Code;

mod common;

#[test]
fn every_code_is_listed_once() {
    let mut seen: Vec<&str> = Code::ALL.iter().map(|c| c.as_str()).collect();
    seen.sort_unstable();
    let n = seen.len();
    seen.dedup();
    assert_eq!(seen.len(), n, "a code listed twice");
    let (code, out, _) = common::run(&["explain"]);
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), n);
}

#[test]
fn every_example_reports_its_code() {
    let dir = std::env::temp_dir().join(format!("fdic-explain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for c in Code::ALL {
        let e = explain(c);
        let path = dir.join(format!("{}.ema", c.as_str()));
        std::fs::write(&path, &e.example).unwrap();
        let p = path.to_str().unwrap();
        let args: Vec<&str> = match e.reported {
            Reported::Check => vec!["check", p],
            Reported::Linearize(m, None) => vec!["linearize", p, "--model", m],
            Reported::Linearize(m, Some(at)) => vec!["linearize", p, "--model", m, "--at", at],
            Reported::Analyze(s) => vec!["analyze", p, "--spec", s],
        };
        let (code, _, err) = common::run(&args);
        assert_ne!(code, 0, "{}: the example was accepted", c.as_str());
        assert!(
            err.contains(&format!("[{}]", c.as_str())),
            "{}: the example reports something else:\n{err}",
            c.as_str()
        );
        // `fdic explain` shows the entry, in either spelling of the code.
        let (code, out, _) = common::run(&["explain", &c.as_str().to_ascii_lowercase()]);
        assert_eq!(code, 0);
        assert!(out.starts_with(c.as_str()) && out.contains("Fix:"), "{out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unknown_code_is_a_usage_error() {
    let (code, _, err) = common::run(&["explain", "E9999"]);
    assert_eq!(code, 2);
    assert!(err.contains("not an fdic error code"), "{err}");
}
