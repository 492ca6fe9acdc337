//! A continuous bank sampled for the target is verified where it runs: on
//! the ZOH-sampled plant. A double integrator sampled at 100 ms leaks from
//! its known input about as much as it sees the fault (the filter's zeros
//! cancel the integrators in continuous time, not after the hold): refused,
//! with the measured leak and the way out; designed on the sampled plant
//! (`design discrete;`) it compiles.

mod common;
use common::run;

const SRC: &str = "transfer DoubleInt (s) {
    input u : control;
    input f : fault;
    output y1, y2;
    G = [ 1/s^2, 1/s^2; 1/s, 1/s ];
}
fdi Sampled for DoubleInt {
    signature [1];
    stability_degree -1;
    sample_time 100 [ms];
    discretize zoh;
}
fdi Designed for DoubleInt {
    signature [1];
    stability_degree 0.9;
    sample_time 100 [ms];
    design discrete;
}
";

fn scratch() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("fdic-sampled-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("dint.ema"), SRC).unwrap();
    d
}

#[test]
fn a_sampled_bank_that_leaks_on_the_sampled_plant_is_refused() {
    let d = scratch();
    let file = d.join("dint.ema");
    let out = d.join("out-sampled");
    let (code, _, err) = run(&[
        "compile",
        file.to_str().unwrap(),
        "--spec",
        "Sampled",
        "--target",
        "c",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("on the sampled plant") && err.contains("design discrete"),
        "{err}"
    );
    assert!(!out.join("sampled.c").exists(), "nothing written");
    let out = d.join("out-designed");
    let (code, stdout, err) = run(&[
        "compile",
        file.to_str().unwrap(),
        "--spec",
        "Designed",
        "--target",
        "c",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("verified on the sampled plant"), "{stdout}");
}

#[test]
fn the_paper_bank_at_1_khz_holds_on_the_sampled_plant() {
    let d = scratch();
    let out = d.join("out-paper");
    let (code, stdout, err) = run(&[
        "compile",
        "models/ema.ema",
        "--spec",
        "PaperDiscrete",
        "--target",
        "c",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // Every residual states its leak on the sampled plant, below a tenth of
    // its weakest fault response.
    let lines: Vec<&str> = stdout.lines().filter(|l| l.contains("leaks")).collect();
    assert_eq!(lines.len(), 3, "{stdout}");
    for l in lines {
        let nums: Vec<f64> = l
            .split("leaks ")
            .nth(1)
            .unwrap()
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        assert!(nums.len() >= 2 && nums[0] <= 0.1 * nums[1], "{l}");
    }
}
