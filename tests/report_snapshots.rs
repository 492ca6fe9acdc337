//! Insta snapshots of the text and markdown reports of every specification
//! in `models/` (`fdic analyze FILE --spec NAME`). Figures at rounding level
//! (`1.2e-15`, exponents −11 and below: decoupling residuals, whose digits are the machine's) are
//! written as `<rounding>`; every other figure is pinned as printed.

mod common;

/// Numbers in scientific notation with an exponent of −11 or below
/// replaced by `<rounding>`.
fn redact_rounding(text: &str) -> String {
    common::map_scientific(text, true, |t| {
        let (_, exp) = t.split_once("e-")?;
        (exp.parse::<i32>().ok()? >= 11).then(|| "<rounding>".to_string())
    })
}

#[test]
fn reports_of_every_specification() {
    let mut files = vec!["models/ema.ema".to_string()];
    files.extend(common::example_files());
    let mut n = 0;
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        let file = fdic_grammar::parse(&src).unwrap();
        let stem = std::path::Path::new(f)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .to_string();
        for spec in &file.specs {
            let name = &spec.name.name;
            for (fmt, ext) in [("text", "txt"), ("markdown", "md")] {
                let (_, out, err) = common::run(&["analyze", f, "--spec", name, "--format", fmt]);
                insta::assert_snapshot!(
                    format!("{stem}__{name}.{ext}"),
                    redact_rounding(&format!("{out}{err}"))
                );
                n += 1;
            }
        }
    }
    assert!(n >= 40, "{n} reports");
}

#[test]
fn redaction_keeps_ordinary_numbers() {
    assert_eq!(
        redact_rounding("decoupling 2.0e-16 (ok, limit 1.0e-8), pole -1.5e-3, 3e-12"),
        "decoupling <rounding> (ok, limit 1.0e-8), pole -1.5e-3, <rounding>"
    );
}
