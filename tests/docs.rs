//! The documentation runs: every fenced code block of `README.md`,
//! `CONTRIBUTING.md` and `docs/*.md` is run or checked here, so that the
//! docs cannot rot. The rules (CONTRIBUTING.md, "Documentation", says the
//! same):
//!
//! - `ema`: a complete `.ema` file, written to a temporary file; `fdic
//!   check` must exit 0. `ema fails=E0xxx`: `fdic check` must fail with
//!   `[E0xxx]` in its standard error. `ema file=NAME.ema`: the block is also
//!   the file `NAME.ema` of the scratch directory, for the commands after
//!   it; `ema file=NAME.ema append`: the block is appended to that file (as
//!   the blocks and commands before it left it) and the whole file must
//!   check.
//! - `sh` and `console`: each line `fdic ARGS` (or `$ fdic ARGS`) runs the
//!   binary under test in the scratch directory, which holds a copy of
//!   `models/`; it must exit 0, or `N` when the line ends with the comment
//!   `# exit N`. `> FILE` writes its standard output to a file. A line
//!   `cargo ...` is not run: its subcommand and flags must be real ones
//!   (`--test NAME` a file of `tests/`, `--bench NAME` of `benches/`,
//!   `--example NAME` of `examples/`, `-p NAME` a workspace package), and
//!   `cargo run [--release] -- ARGS` runs `fdic ARGS`. In a `console` block
//!   a line without `$ ` is output; in a `sh` block any other line that is
//!   not blank or a comment fails (write other commands in the text).
//! - `c`: a complete C program, compiled with gcc (C99, `-Wall -Wextra
//!   -Werror -pedantic`) together with the generated sources it includes
//!   (`#include "NAME.h"`: the `NAME.h` and `NAME.c` an earlier command
//!   wrote), then run: it must exit 0. `rust`: a complete program, compiled
//!   with rustc and run: it must exit 0.
//! - `python`: a step of a Python session (`docs/python.md`); not run here
//!   (`cargo test` needs no Python) but by the package's pytest suite
//!   (`compiler/python/tests/test_docs.py`, in CI), every block of a page
//!   in order in one namespace.
//! - `text`: output or excerpts shown to the reader; not run.
//! - Any other info string, or none, fails: nothing escapes.
//!
//! The blocks of one file run in order, in one scratch directory of their
//! own (one test per file, so files run in parallel).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const FDIC: &str = env!("CARGO_BIN_EXE_fdic");

/// Every documentation file, each run by one test below.
const DOCS: &[&str] = &[
    "README.md",
    "CONTRIBUTING.md",
    "docs/README.md",
    "docs/architecture.md",
    "docs/benchmarks.md",
    "docs/cli.md",
    "docs/codegen.md",
    "docs/language.md",
    "docs/models.md",
    "docs/numerics.md",
    "docs/python.md",
    "docs/runtime.md",
    "docs/simulation.md",
    "docs/tutorial.md",
];

/// A fenced code block: the line of its opening fence, its info string
/// and its text.
struct Block {
    line: usize,
    info: String,
    body: String,
}

/// The fenced code blocks of a Markdown text (``` or ~~~ fences, at any
/// indentation; the opening fence's indentation is removed from the body).
fn blocks(text: &str) -> Result<Vec<Block>, String> {
    /// An opened fence: its character and length, its indentation, the block so far.
    struct Open {
        fence: char,
        len: usize,
        indent: usize,
        block: Block,
    }
    let mut out = Vec::new();
    let mut open: Option<Open> = None;
    for (i, raw) in text.lines().enumerate() {
        let trimmed = raw.trim_start();
        let indent = raw.len() - trimmed.len();
        let fence = |s: &str| -> Option<(char, usize)> {
            let c = s.chars().next()?;
            if c != '`' && c != '~' {
                return None;
            }
            let n = s.chars().take_while(|&x| x == c).count();
            (n >= 3).then_some((c, n))
        };
        match &mut open {
            None => {
                if let Some((c, n)) = fence(trimmed) {
                    open = Some(Open {
                        fence: c,
                        len: n,
                        indent,
                        block: Block {
                            line: i + 1,
                            info: trimmed[n..].trim().to_string(),
                            body: String::new(),
                        },
                    });
                }
            }
            Some(o) => {
                if let Some((c, n)) = fence(trimmed) {
                    if c == o.fence && n >= o.len && trimmed[n..].trim().is_empty() {
                        out.push(open.take().unwrap().block);
                        continue;
                    }
                }
                o.block.body.push_str(&raw[indent.min(o.indent)..]);
                o.block.body.push('\n');
            }
        }
    }
    match open {
        Some(o) => Err(format!(
            "line {}: a code block is never closed",
            o.block.line
        )),
        None => Ok(out),
    }
}

/// The scratch directory of one documentation file: a fresh copy of `models/`.
fn scratch(doc: &str) -> PathBuf {
    let name: String = doc
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect();
    let d = std::env::temp_dir().join(format!("fdic-docs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    copy_dir(&Path::new(ROOT).join("models"), &d.join("models"));
    d
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// The tail of a text, for messages.
fn tail(s: &[u8]) -> String {
    let s = String::from_utf8_lossy(s);
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(15)..].join("\n")
}

fn explain(o: &Output) -> String {
    format!(
        "exit code {:?}\n--- stdout (end)\n{}\n--- stderr (end)\n{}",
        o.status.code(),
        tail(&o.stdout),
        tail(&o.stderr)
    )
}

/// A word of a command line; `quoted` if any part of it was quoted.
struct Word {
    text: String,
    quoted: bool,
}

/// A command line split as a POSIX shell splits it (quotes, backslashes,
/// `#` comments), with its comment. Pipes, lists, input redirection and
/// substitutions are refused: a doc line is one command.
fn split(line: &str) -> Result<(Vec<Word>, Option<String>), String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let (mut in_word, mut quoted) = (false, false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            ' ' | '\t' => {
                if in_word {
                    words.push(Word {
                        text: std::mem::take(&mut cur),
                        quoted,
                    });
                    (in_word, quoted) = (false, false);
                }
            }
            '#' if !in_word => {
                let rest: String = chars.collect();
                return Ok((words, Some(rest.trim().to_string())));
            }
            '\'' => {
                (in_word, quoted) = (true, true);
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(x) => cur.push(x),
                        None => return Err("an unclosed single quote".into()),
                    }
                }
            }
            '"' => {
                (in_word, quoted) = (true, true);
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => match chars.next() {
                            Some(x @ ('"' | '\\' | '$' | '`')) => cur.push(x),
                            Some(x) => {
                                cur.push('\\');
                                cur.push(x);
                            }
                            None => return Err("an unclosed double quote".into()),
                        },
                        Some('$' | '`') => {
                            return Err("a substitution (`$`, a backquote) in a doc command".into())
                        }
                        Some(x) => cur.push(x),
                        None => return Err("an unclosed double quote".into()),
                    }
                }
            }
            '\\' => {
                in_word = true;
                if let Some(x) = chars.next() {
                    cur.push(x);
                }
            }
            '|' | '&' | ';' | '<' | '`' | '$' | '(' | ')' => {
                return Err(format!(
                    "`{c}`: a doc command is one command (no pipes, lists, substitutions or input redirection)"
                ))
            }
            _ => {
                in_word = true;
                cur.push(c);
            }
        }
    }
    if in_word {
        words.push(Word { text: cur, quoted });
    }
    Ok((words, None))
}

/// The exit code a comment asks for (`# exit N`, possibly followed by a
/// remark); 0 without one.
fn expected_exit(comment: Option<&str>) -> Result<i32, String> {
    let Some(c) = comment else { return Ok(0) };
    let Some(rest) = c.strip_prefix("exit ") else {
        return Ok(0);
    };
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits
        .parse()
        .map_err(|_| format!("`# {c}`: `# exit N` takes a number"))
}

/// Arguments and the standard-output redirection (`> FILE`) of a command.
fn redirect(words: &[Word]) -> Result<(Vec<String>, Option<String>), String> {
    let mut args = Vec::new();
    let mut to = None;
    let mut i = 0;
    while i < words.len() {
        let w = &words[i];
        if !w.quoted && w.text.starts_with('>') {
            if w.text.starts_with(">>") || to.is_some() {
                return Err("one `> FILE` per command (no `>>`)".into());
            }
            let file = if w.text.len() > 1 {
                w.text[1..].to_string()
            } else {
                i += 1;
                words.get(i).ok_or("`>` without a file")?.text.to_string()
            };
            to = Some(file);
        } else if !w.quoted && w.text.contains('>') {
            return Err(format!("`{}`: only `> FILE` redirects (no `2>`)", w.text));
        } else {
            args.push(w.text.clone());
        }
        i += 1;
    }
    Ok((args, to))
}

/// Run `fdic ARGS` in `dir`: exit code `want` (and stdout into `to`).
fn run_fdic(
    dir: &Path,
    env: &[(String, String)],
    args: &[String],
    to: Option<&str>,
    want: i32,
) -> Result<(), String> {
    let o = Command::new(FDIC)
        .args(args)
        .current_dir(dir)
        .envs(env.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .output()
        .map_err(|e| format!("cannot run fdic: {e}"))?;
    if o.status.code() != Some(want) {
        return Err(format!(
            "`fdic {}`: expected exit code {want}\n{}",
            args.join(" "),
            explain(&o)
        ));
    }
    if let Some(f) = to {
        std::fs::write(dir.join(f), &o.stdout).map_err(|e| format!("`> {f}`: {e}"))?;
    }
    Ok(())
}

/// The names of the workspace's packages.
fn packages() -> Vec<String> {
    ["", "grammar", "compiler", "runtime"]
        .iter()
        .filter_map(|d| {
            let toml = std::fs::read_to_string(Path::new(ROOT).join(d).join("Cargo.toml")).ok()?;
            let line = toml
                .lines()
                .find(|l| l.trim_start().starts_with("name = "))?;
            Some(line.split('"').nth(1)?.to_string())
        })
        .collect()
}

/// Check `cargo ARGS` (not run): a real subcommand, real flags, existing
/// targets. For `cargo run [--release] -- ARGS`: the `fdic` arguments.
fn check_cargo(words: &[Word]) -> Result<Option<Vec<Word>>, String> {
    const SUBCOMMANDS: &[&str] = &[
        "build", "check", "test", "run", "bench", "install", "fmt", "clippy", "doc", "clean",
    ];
    const SWITCHES: &[&str] = &[
        "--release",
        "--workspace",
        "--all",
        "--all-targets",
        "--all-features",
        "--no-run",
        "--no-fail-fast",
        "--lib",
        "--bins",
        "--tests",
        "--benches",
        "--examples",
        "--doc",
        "--locked",
        "--offline",
        "--frozen",
        "--quiet",
        "-q",
        "--verbose",
        "-v",
    ];
    let sub = words.first().ok_or("`cargo` without a subcommand")?;
    if !SUBCOMMANDS.contains(&sub.text.as_str()) {
        return Err(format!("`cargo {}`: not a cargo subcommand", sub.text));
    }
    let sub = sub.text.as_str();
    let (mut example, mut positional) = (false, 0);
    let mut i = 1;
    while i < words.len() {
        let w = words[i].text.as_str();
        if w == "--" {
            return Ok((sub == "run" && !example).then(|| {
                words[i + 1..]
                    .iter()
                    .map(|w| Word {
                        text: w.text.clone(),
                        quoted: w.quoted,
                    })
                    .collect()
            }));
        }
        if !words[i].quoted && w.starts_with('>') {
            i += 2;
            continue;
        }
        let (flag, inline) = match w.split_once('=') {
            Some((f, v)) if w.starts_with('-') => (f, Some(v.to_string())),
            _ => (w, None),
        };
        if SWITCHES.contains(&flag) {
            i += 1;
            continue;
        }
        let with_value = [
            "--test",
            "--bench",
            "--example",
            "--bin",
            "--path",
            "-p",
            "--package",
            "--features",
            "--target-dir",
            "-j",
            "--jobs",
        ];
        if with_value.contains(&flag) {
            let value = match inline {
                Some(v) => v,
                None => {
                    i += 1;
                    words
                        .get(i)
                        .ok_or_else(|| format!("`{flag}` without a value"))?
                        .text
                        .clone()
                }
            };
            let root = Path::new(ROOT);
            let ok = match flag {
                "--test" => root.join("tests").join(format!("{value}.rs")).is_file(),
                "--bench" => root.join("benches").join(format!("{value}.rs")).is_file(),
                "--example" => {
                    example = true;
                    root.join("examples").join(format!("{value}.rs")).is_file()
                }
                "--bin" => value == "fdic",
                "--path" => root.join(&value).join("Cargo.toml").is_file(),
                "-p" | "--package" => packages().contains(&value),
                _ => true,
            };
            if !ok {
                return Err(format!("`cargo {sub} {flag} {value}`: no such target"));
            }
            i += 1;
            continue;
        }
        if w.starts_with('-') {
            return Err(format!(
                "`cargo {sub} {w}`: a flag this test does not know (add it to `check_cargo` if it is real)"
            ));
        }
        positional += 1;
        if !(matches!(sub, "test" | "bench") && positional == 1) {
            return Err(format!("`cargo {sub} ... {w}`: an unexpected argument"));
        }
        i += 1;
    }
    Ok(None)
}

/// One command line of a `sh` or `console` block.
fn run_line(dir: &Path, line: &str) -> Result<(), String> {
    let (words, comment) = split(line)?;
    let want = expected_exit(comment.as_deref())?;
    let mut env = Vec::new();
    let mut k = 0;
    while let Some(w) = words.get(k) {
        let Some((name, value)) = w.text.split_once('=') else {
            break;
        };
        if w.quoted
            || name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
        {
            break;
        }
        env.push((name.to_string(), value.to_string()));
        k += 1;
    }
    let words = &words[k..];
    let Some(cmd) = words.first() else {
        return Err("an environment assignment without a command".into());
    };
    match cmd.text.as_str() {
        "fdic" => {
            let (args, to) = redirect(&words[1..])?;
            run_fdic(dir, &env, &args, to.as_deref(), want)
        }
        "cargo" => match check_cargo(&words[1..])? {
            Some(args) => {
                let (args, to) = redirect(&args)?;
                run_fdic(dir, &env, &args, to.as_deref(), want)
            }
            None => Ok(()),
        },
        other => Err(format!(
            "`{other}`: only `fdic` and `cargo` lines may be in a doc's sh or console block (write other commands in the text)"
        )),
    }
}

/// The lines of a `sh` or `console` block to run, with their line
/// numbers: continuation lines joined, comments and output left out.
fn command_lines(body: &str, console: bool) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut pending: Option<(usize, String)> = None;
    for (i, raw) in body.lines().enumerate() {
        let (n, text) = match pending.take() {
            Some((n, mut acc)) => {
                acc.push(' ');
                acc.push_str(raw.trim());
                (n, acc)
            }
            None => {
                let t = raw.trim();
                let t = match t.strip_prefix("$ ") {
                    Some(cmd) => cmd.trim().to_string(),
                    None if console => continue,
                    None => t.to_string(),
                };
                if t.is_empty() || t.starts_with('#') {
                    continue;
                }
                (i, t)
            }
        };
        match text.strip_suffix('\\') {
            Some(head) => pending = Some((n, head.trim_end().to_string())),
            None => out.push((n, text)),
        }
    }
    if let Some(p) = pending {
        out.push(p);
    }
    out
}

/// `fdic check FILE` (in `dir`) must exit 0, or fail with `fails` in stderr.
fn check_ema(dir: &Path, file: &str, fails: Option<&str>) -> Result<(), String> {
    let o = Command::new(FDIC)
        .args(["check", file])
        .current_dir(dir)
        .output()
        .map_err(|e| format!("cannot run fdic: {e}"))?;
    match fails {
        None if o.status.success() => Ok(()),
        None => Err(format!("`fdic check` rejects the model\n{}", explain(&o))),
        Some(code) => {
            let err = String::from_utf8_lossy(&o.stderr);
            if o.status.code() == Some(1) && err.contains(&format!("[{code}]")) {
                Ok(())
            } else {
                Err(format!(
                    "expected `fdic check` to fail with {code}\n{}",
                    explain(&o)
                ))
            }
        }
    }
}

fn ema_block(dir: &Path, b: &Block, attrs: &[&str]) -> Result<(), String> {
    let (mut file, mut append, mut fails) = (None, false, None);
    for a in attrs {
        if let Some(f) = a.strip_prefix("file=") {
            if f.contains('/') || f.contains("..") || !f.ends_with(".ema") {
                return Err(format!("`file={f}`: a plain file name ending in `.ema`"));
            }
            file = Some(f.to_string());
        } else if *a == "append" {
            append = true;
        } else if let Some(c) = a.strip_prefix("fails=") {
            let ok =
                c.len() == 5 && c.starts_with('E') && c[1..].chars().all(|x| x.is_ascii_digit());
            if !ok {
                return Err(format!("`fails={c}`: an error code, e.g. `fails=E0202`"));
            }
            fails = Some(c.to_string());
        } else {
            return Err(format!(
                "`{a}`: not an attribute of an ema block (file=, append, fails=)"
            ));
        }
    }
    if append && file.is_none() {
        return Err("`append` needs `file=NAME.ema`".into());
    }
    if fails.is_some() && file.is_some() {
        return Err("a `fails=` block is not a file of the scratch directory".into());
    }
    let name = file.unwrap_or_else(|| format!("doc-{}.ema", b.line));
    let path = dir.join(&name);
    if append {
        let mut text = std::fs::read_to_string(&path)
            .map_err(|e| format!("`append` to `{name}`, which an earlier block must write: {e}"))?;
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push('\n');
        text.push_str(&b.body);
        std::fs::write(&path, text).unwrap();
    } else {
        std::fs::write(&path, &b.body).unwrap();
    }
    check_ema(dir, &name, fails.as_deref())
}

/// The newest file named `name` under `dir`.
fn newest(dir: &Path, name: &str) -> Option<PathBuf> {
    let mut best: Option<(std::time::SystemTime, PathBuf)> = None;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).ok()?.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|f| f == name) {
                let t = e.metadata().ok()?.modified().ok()?;
                if best.as_ref().is_none_or(|(b, _)| t >= *b) {
                    best = Some((t, p));
                }
            }
        }
    }
    best.map(|(_, p)| p)
}

/// Run a built program in `dir`: exit code 0.
fn run_program(dir: &Path, exe: &Path) -> Result<(), String> {
    let o = Command::new(exe)
        .current_dir(dir)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", exe.display()))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!("the program failed\n{}", explain(&o)))
    }
}

fn c_block(dir: &Path, b: &Block) -> Result<(), String> {
    let src = dir.join(format!("doc-{}.c", b.line));
    std::fs::write(&src, &b.body).unwrap();
    let exe = dir.join(format!("doc-{}-c", b.line));
    let mut cmd = Command::new("gcc");
    cmd.args([
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-pedantic",
        "-O1",
    ])
    .current_dir(dir)
    .arg(&src);
    for l in b.body.lines() {
        let Some(h) = l
            .trim()
            .strip_prefix("#include \"")
            .and_then(|r| r.strip_suffix('"'))
        else {
            continue;
        };
        let header = newest(dir, h).ok_or_else(|| {
            format!("`#include \"{h}\"`: no command before this block wrote `{h}`")
        })?;
        let folder = header.parent().unwrap();
        cmd.arg("-I").arg(folder);
        let c = header.with_extension("c");
        if c.is_file() {
            cmd.arg(c);
        }
    }
    let o = cmd
        .arg("-o")
        .arg(&exe)
        .output()
        .map_err(|e| format!("cannot run gcc: {e}"))?;
    if !o.status.success() {
        return Err(format!("gcc rejects the program\n{}", explain(&o)));
    }
    run_program(dir, &exe)
}

fn rust_block(dir: &Path, b: &Block) -> Result<(), String> {
    let src = dir.join(format!("doc-{}.rs", b.line));
    std::fs::write(&src, &b.body).unwrap();
    let exe = dir.join(format!("doc-{}-rs", b.line));
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let o = Command::new(rustc)
        .args(["--edition", "2021", "--crate-name", "doc"])
        .current_dir(dir)
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .output()
        .map_err(|e| format!("cannot run rustc: {e}"))?;
    if !o.status.success() {
        return Err(format!("rustc rejects the program\n{}", explain(&o)));
    }
    run_program(dir, &exe)
}

/// Run every block of one documentation file; every failure, with its line.
fn run_doc(doc: &str) {
    let start = Instant::now();
    let text = std::fs::read_to_string(Path::new(ROOT).join(doc)).unwrap();
    let blocks = blocks(&text).unwrap_or_else(|e| panic!("{doc}: {e}"));
    let dir = scratch(doc);
    let mut failures = Vec::new();
    for b in &blocks {
        let mut words = b.info.split_whitespace();
        let lang = words.next().unwrap_or("");
        let attrs: Vec<&str> = words.collect();
        let r = match lang {
            "ema" => ema_block(&dir, b, &attrs),
            "sh" | "console" if attrs.is_empty() => {
                let mut r = Ok(());
                for (k, line) in command_lines(&b.body, lang == "console") {
                    if let Err(e) = run_line(&dir, &line) {
                        r = Err(format!("line {}: `{line}`: {e}", b.line + 1 + k));
                        break;
                    }
                }
                r
            }
            "c" if attrs.is_empty() => c_block(&dir, b),
            "rust" if attrs.is_empty() => rust_block(&dir, b),
            "text" => Ok(()),
            // (Run by compiler/python/tests/test_docs.py.)
            "python" if attrs.is_empty() => Ok(()),
            "" => Err(
                "a code block without an info string (ema, sh, console, c, rust or text)".into(),
            ),
            _ => Err(format!(
                "info string `{}`: not one of ema, sh, console, c, rust, python, text",
                b.info
            )),
        };
        if let Err(e) = r {
            failures.push(format!("{doc}:{}: {e}", b.line));
        }
    }
    eprintln!(
        "{doc}: {} code blocks in {:.1} s",
        blocks.len(),
        start.elapsed().as_secs_f64()
    );
    if failures.is_empty() {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        panic!(
            "{} of {} code blocks fail (scratch directory {}):\n\n{}",
            failures.len(),
            blocks.len(),
            dir.display(),
            failures.join("\n\n")
        );
    }
}

macro_rules! doc_tests {
    ($($name:ident => $file:literal,)*) => {
        $(
            #[test]
            fn $name() {
                run_doc($file);
            }
        )*
        /// Every documentation file has its test.
        #[test]
        fn every_doc_has_a_test() {
            let tested = [$($file),*];
            assert_eq!(tested.len(), DOCS.len());
            for d in DOCS {
                assert!(tested.contains(d), "{d} has no test");
            }
            let mut found: Vec<String> = vec!["README.md".into(), "CONTRIBUTING.md".into()];
            for e in std::fs::read_dir(Path::new(ROOT).join("docs")).unwrap() {
                let name = e.unwrap().file_name().to_string_lossy().to_string();
                if name.ends_with(".md") {
                    found.push(format!("docs/{name}"));
                }
            }
            for f in &found {
                assert!(DOCS.contains(&f.as_str()), "{f} is not in DOCS: add it (and its test)");
            }
        }
    };
}

doc_tests! {
    readme => "README.md",
    contributing => "CONTRIBUTING.md",
    docs_readme => "docs/README.md",
    architecture => "docs/architecture.md",
    benchmarks => "docs/benchmarks.md",
    cli => "docs/cli.md",
    codegen => "docs/codegen.md",
    language => "docs/language.md",
    models => "docs/models.md",
    numerics => "docs/numerics.md",
    python => "docs/python.md",
    runtime => "docs/runtime.md",
    simulation => "docs/simulation.md",
    tutorial => "docs/tutorial.md",
}

/// CI runs the README's test command (`.ci/run`): it stays, as written.
#[test]
fn readme_keeps_the_two_commands() {
    let text = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    for cmd in [
        "cargo run --release -- analyze models/ema.ema",
        "cargo test --workspace --release",
    ] {
        let in_block = blocks(&text)
            .unwrap()
            .iter()
            .any(|b| b.info == "sh" && b.body.lines().any(|l| l.trim().starts_with(cmd)));
        assert!(in_block, "README.md: `{cmd}` is not in a sh block");
    }
}

/// The splitting and checking rules themselves.
#[test]
fn the_rules_hold() {
    let b = blocks("a\n```ema file=x.ema\nmodel M {}\n```\n  ~~~~text\n  out\n  ~~~~\n").unwrap();
    assert_eq!(b.len(), 2);
    assert_eq!((b[0].line, b[0].info.as_str()), (2, "ema file=x.ema"));
    assert_eq!(b[1].body, "out\n");
    assert!(blocks("```sh\nfdic check x\n").is_err());
    let (w, c) = split("fdic analyze 'a b.ema' --spec S   # exit 1 (infeasible)").unwrap();
    let w: Vec<&str> = w.iter().map(|w| w.text.as_str()).collect();
    assert_eq!(w, ["fdic", "analyze", "a b.ema", "--spec", "S"]);
    assert_eq!(expected_exit(c.as_deref()), Ok(1));
    assert_eq!(expected_exit(Some("the main job")), Ok(0));
    assert!(split("fdic check x | head").is_err());
    let cargo = |l: &str| check_cargo(&split(l).unwrap().0[1..]).map(|a| a.is_some());
    assert_eq!(cargo("cargo test --workspace --release"), Ok(false));
    assert_eq!(
        cargo("cargo run --release -- analyze models/ema.ema"),
        Ok(true)
    );
    assert_eq!(
        cargo("cargo run --release --example fleet_model -- 20"),
        Ok(false)
    );
    assert!(cargo("cargo test --release --test no_such_test").is_err());
    assert!(cargo("cargo tset").is_err());
    assert!(cargo("cargo build --relaese").is_err());
    let lines = command_lines("$ fdic check a.ema\nout\n$ fdic x \\\n  --y\n", true);
    assert_eq!(
        lines,
        [
            (0, "fdic check a.ema".to_string()),
            (2, "fdic x --y".to_string())
        ]
    );
}
