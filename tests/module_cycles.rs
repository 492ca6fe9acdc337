//! No two modules of a crate use each other (a parent and its own children
//! aside): every path `crate::…`, `super::…` or `self::…` in code (comments
//! and doc links are not uses) is resolved to the longest module it names,
//! and a pair with uses both ways is a cycle to break.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module name (`a::b`, `""` for the crate root) → its source without comment lines.
fn modules(root: &Path) -> BTreeMap<String, String> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, root, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(root).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if parts.last().is_some_and(|l| l == "mod") {
                    parts.pop();
                }
                if parts == ["lib"] || parts == ["main"] {
                    parts.clear();
                }
                let src: String = std::fs::read_to_string(&p)
                    .unwrap()
                    .lines()
                    .filter(|l| !l.trim_start().starts_with("//"))
                    .collect::<Vec<_>>()
                    .join("\n");
                out.insert(parts.join("::"), src);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// The module pairs that use each other.
fn cycles(root: &Path) -> Vec<(String, String)> {
    let mods = modules(root);
    let mut edges: BTreeSet<(String, String)> = BTreeSet::new();
    for (m, src) in &mods {
        let bytes = src.as_bytes();
        for start in ["crate::", "super::", "self::"] {
            let mut from = 0;
            while let Some(k) = src[from..].find(start) {
                let i = from + k;
                from = i + start.len();
                if i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_') {
                    continue;
                }
                let end = src[i..]
                    .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == ':'))
                    .map_or(src.len(), |e| i + e);
                let segs: Vec<&str> = src[i..end].split("::").filter(|s| !s.is_empty()).collect();
                let mut base: Vec<&str> = if m.is_empty() {
                    Vec::new()
                } else {
                    m.split("::").collect()
                };
                let mut rest = &segs[..];
                match rest.first() {
                    Some(&"crate") => {
                        base.clear();
                        rest = &rest[1..];
                    }
                    Some(&"self") => rest = &rest[1..],
                    _ => {
                        while rest.first() == Some(&"super") {
                            base.pop();
                            rest = &rest[1..];
                        }
                    }
                }
                let full: Vec<&str> = base.iter().copied().chain(rest.iter().copied()).collect();
                let target = (1..=full.len())
                    .rev()
                    .map(|k| full[..k].join("::"))
                    .find(|n| mods.contains_key(n));
                if let Some(t) = target {
                    let nested =
                        t.starts_with(&format!("{m}::")) || m.starts_with(&format!("{t}::"));
                    if &t != m && !m.is_empty() && !nested {
                        edges.insert((m.clone(), t));
                    }
                }
            }
        }
    }
    edges
        .iter()
        .filter(|(a, b)| a < b && edges.contains(&(b.clone(), a.clone())))
        .cloned()
        .collect()
}

#[test]
fn no_two_modules_use_each_other() {
    for root in ["src", "compiler/src", "runtime/src", "grammar/src"] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(root);
        if !dir.exists() {
            continue;
        }
        let found = cycles(&dir);
        assert!(
            found.is_empty(),
            "{root}: modules that use each other: {found:?}"
        );
    }
}
