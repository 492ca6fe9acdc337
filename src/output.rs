//! Every file a command writes goes through here: all or none, never over
//! an input, never half-written.
//!
//! [`write_all_or_none`] checks every target before it touches any (not a
//! directory, its directory exists, no two targets the same file, no target
//! one of the command's inputs), writes each text to a temporary file beside
//! its target under a short name (`.fdic.<pid>.<n>.tmp`, so that any valid
//! target name works), then renames the temporaries over the targets; a
//! rename that fails puts back the files already replaced (kept as hard
//! links until the last rename succeeded). [`edit_locked`] is the
//! read-modify-write of a file that other runs may edit at the same time
//! (`validate --write-thresholds` on a model file): under an exclusive lock
//! on the file, re-read, edited, and replaced the same way.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNT: AtomicU64 = AtomicU64::new(0);

fn dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A file beside `path`, `.fdic.<pid>.<n>.<ext>`, created exclusively.
fn sibling(path: &Path, ext: &str) -> std::io::Result<(PathBuf, std::fs::File)> {
    let dir = dir_of(path);
    for _ in 0..100 {
        let p = dir.join(format!(
            ".fdic.{}.{}.{ext}",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        ));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&p)
        {
            Ok(f) => return Ok((p, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no free temporary name"))
}

/// A temporary file beside `path` holding `text`, synced.
fn write_temp(path: &Path, text: &str) -> std::io::Result<PathBuf> {
    let (tmp, mut f) = sibling(path, "tmp")?;
    if let Err(e) = f.write_all(text.as_bytes()).and_then(|_| f.sync_all()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(tmp)
}

/// The file a path names, for comparisons: the canonical directory and the
/// file name (the file itself need not exist), and its (device, inode)
/// when it exists.
fn identity(path: &Path) -> (Option<PathBuf>, Option<(u64, u64)>) {
    use std::os::unix::fs::MetadataExt;
    let id = std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()));
    let canon = std::fs::canonicalize(dir_of(path))
        .ok()
        .and_then(|d| path.file_name().map(|n| d.join(n)));
    (canon, id)
}

fn same_file(
    a: &(Option<PathBuf>, Option<(u64, u64)>),
    b: &(Option<PathBuf>, Option<(u64, u64)>),
) -> bool {
    (a.1.is_some() && a.1 == b.1) || (a.0.is_some() && a.0 == b.0)
}

/// What is wrong with writing `files` (nothing touched yet), if anything.
fn check_targets(files: &[(&Path, String)], inputs: &[&Path]) -> Result<(), String> {
    let ids: Vec<_> = files.iter().map(|(p, _)| identity(p)).collect();
    let input_ids: Vec<_> = inputs.iter().map(|p| identity(p)).collect();
    for (k, (p, _)) in files.iter().enumerate() {
        let shown = p.display();
        if p.file_name().is_none() {
            return Err(format!("cannot write `{shown}`: it names no file"));
        }
        if p.is_dir() {
            return Err(format!(
                "cannot write `{shown}`: it is a directory\n  help: name a file (nothing was written)"
            ));
        }
        let dir = dir_of(p);
        if !dir.is_dir() {
            return Err(format!(
                "cannot write `{shown}`: the directory `{}` does not exist (nothing was written)",
                dir.display()
            ));
        }
        for (j, q) in files.iter().enumerate().take(k) {
            if same_file(&ids[j], &ids[k]) {
                return Err(format!(
                    "`{}` and `{shown}` are the same file: one would overwrite the other\n  help: give each output its own file (nothing was written)",
                    q.0.display()
                ));
            }
        }
        for (i, inp) in inputs.iter().enumerate() {
            if same_file(&input_ids[i], &ids[k]) {
                return Err(format!(
                    "`{shown}` is an input of this command (`{}`): writing it would destroy it\n  help: write the output to another file (nothing was written)",
                    inp.display()
                ));
            }
        }
    }
    Ok(())
}

/// Write every `(path, text)` or none (see the module documentation);
/// `inputs` are the files the command read, which no output may replace.
pub(crate) fn write_all_or_none(files: &[(&Path, String)], inputs: &[&Path]) -> Result<(), String> {
    check_targets(files, inputs)?;
    let mut temps = Vec::new();
    let cleanup = |temps: &[PathBuf]| {
        for t in temps {
            let _ = std::fs::remove_file(t);
        }
    };
    for (p, t) in files {
        match write_temp(p, t) {
            Ok(tmp) => temps.push(tmp),
            Err(e) => {
                cleanup(&temps);
                return Err(format!(
                    "cannot write `{}`: {e} (nothing was written)",
                    p.display()
                ));
            }
        }
    }
    // Old files kept (hard links) until every rename has succeeded.
    let mut backups: Vec<Option<PathBuf>> = Vec::new();
    for (p, _) in files {
        let b = if p.exists() {
            match sibling(p, "bak") {
                Ok((b, _)) => {
                    let _ = std::fs::remove_file(&b);
                    std::fs::hard_link(p, &b)
                        .or_else(|_| std::fs::copy(p, &b).map(|_| ()))
                        .ok()
                        .map(|_| b)
                }
                Err(_) => None,
            }
        } else {
            None
        };
        backups.push(b);
    }
    for (k, (tmp, (p, _))) in temps.iter().zip(files).enumerate() {
        if let Err(e) = std::fs::rename(tmp, p) {
            for j in 0..k {
                match &backups[j] {
                    Some(b) => {
                        let _ = std::fs::rename(b, files[j].0);
                    }
                    None => {
                        let _ = std::fs::remove_file(files[j].0);
                    }
                }
            }
            cleanup(&temps[k..]);
            for b in backups.iter().skip(k).flatten() {
                let _ = std::fs::remove_file(b);
            }
            return Err(format!(
                "cannot write `{}`: {e} (every file is as it was)",
                p.display()
            ));
        }
    }
    for b in backups.iter().flatten() {
        let _ = std::fs::remove_file(b);
    }
    Ok(())
}

/// Read-modify-write of `path` under an exclusive lock on it: `edit` gets
/// the file's text as it is now (another run may have changed it since it
/// was first read) and returns the new text, which replaces the file
/// atomically. Concurrent edits are serialized: none is lost.
pub(crate) fn edit_locked(
    path: &Path,
    edit: impl Fn(&str) -> Result<String, String>,
) -> Result<(), String> {
    use std::os::unix::fs::MetadataExt;
    let shown = path.display();
    for _ in 0..1000 {
        let mut f = std::fs::File::open(path).map_err(|e| format!("cannot open `{shown}`: {e}"))?;
        f.lock()
            .map_err(|e| format!("cannot lock `{shown}`: {e}"))?;
        // The file may have been replaced while this run waited: the lock
        // is on the file it opened, which must still be the one at `path`.
        let held = f.metadata().map(|m| (m.dev(), m.ino())).ok();
        let now = std::fs::metadata(path).map(|m| (m.dev(), m.ino())).ok();
        if held.is_none() || held != now {
            continue;
        }
        let mut text = String::new();
        f.read_to_string(&mut text)
            .map_err(|e| format!("cannot read `{shown}`: {e}"))?;
        let new = edit(&text)?;
        return write_all_or_none(&[(path, new)], &[]);
    }
    Err(format!("cannot lock `{shown}`: it keeps being replaced"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("fdic-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn nothing_is_replaced_when_one_target_is_a_directory() {
        let d = dir("dir");
        let a = d.join("a.h");
        std::fs::write(&a, "old").unwrap();
        std::fs::create_dir(d.join("b.c")).unwrap();
        let e = write_all_or_none(&[(&a, "new".into()), (&d.join("b.c"), "x".into())], &[]);
        assert!(e.unwrap_err().contains("is a directory"));
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old");
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            2,
            "no temporary left"
        );
    }

    #[test]
    fn same_file_twice_and_inputs_are_refused() {
        let d = dir("same");
        let a = d.join("x.csv");
        let e = write_all_or_none(&[(&a, "1".into()), (&d.join("./x.csv"), "2".into())], &[]);
        assert!(e.unwrap_err().contains("same file"));
        std::fs::write(&a, "input").unwrap();
        let e = write_all_or_none(&[(&d.join("x.csv"), "out".into())], &[&a]);
        assert!(e.unwrap_err().contains("input"));
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "input");
    }

    #[test]
    fn long_names_and_concurrent_edits() {
        let d = dir("long");
        let long = d.join(format!("{}.csv", "n".repeat(240)));
        write_all_or_none(&[(&long, "ok".into())], &[]).unwrap();
        assert_eq!(std::fs::read_to_string(&long).unwrap(), "ok");
        let f = d.join("count.txt");
        std::fs::write(&f, "0").unwrap();
        let threads: Vec<_> = (0..8)
            .map(|_| {
                let f = f.clone();
                std::thread::spawn(move || {
                    edit_locked(&f, |t| {
                        Ok((t.trim().parse::<u32>().unwrap() + 1).to_string())
                    })
                    .unwrap()
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "8", "no edit lost");
    }
}
