//! Profile target: the Paper specification analyzed in-process, repeatedly.
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|x| x.parse().ok())
        .unwrap_or(500);
    let args: Vec<String> = [
        "fdic",
        "analyze",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--format",
        "json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let t = std::time::Instant::now();
    for _ in 0..n {
        let (mut out, mut err) = (Vec::new(), Vec::new());
        assert_eq!(fdic::run(&args, &mut out, &mut err), 0);
    }
    println!("{:?} per run", t.elapsed() / n as u32);
}
