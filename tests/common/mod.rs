//! Helpers shared by the end-to-end tests.

/// Run `fdic ARGS…` in-process: exit code, standard output, standard error.
#[allow(dead_code)]
pub fn run(args: &[&str]) -> (i32, String, String) {
    let args: Vec<String> = std::iter::once("fdic")
        .chain(args.iter().copied())
        .map(String::from)
        .collect();
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = fdic::run(&args, &mut out, &mut err);
    (
        code,
        String::from_utf8(out).unwrap(),
        String::from_utf8(err).unwrap(),
    )
}

/// The worked models `models/examples/*.ema`, sorted, as paths relative to the repository.
#[allow(dead_code)]
pub fn example_files() -> Vec<String> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/models/examples");
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            format!(
                "models/examples/{}",
                e.unwrap().file_name().to_string_lossy()
            )
        })
        .filter(|p| p.ends_with(".ema"))
        .collect();
    v.sort();
    v
}
