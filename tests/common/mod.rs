//! Helpers shared by the end-to-end tests.

/// Run `fdic ARGS…` in-process: exit code, standard output, standard error.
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
