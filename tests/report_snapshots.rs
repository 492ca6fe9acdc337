//! Insta snapshots of the text and markdown reports of every specification
//! in `models/` (`fdic analyze FILE --spec NAME`). Figures at rounding level
//! (`1.2e-15`, exponents −11 and below: decoupling residuals, whose digits are the machine's) are
//! written as `<rounding>`; every other figure is pinned as printed.

mod common;

/// Numbers in scientific notation with an exponent of −11 or below
/// replaced by `<rounding>`.
fn redact_rounding(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::new();
    let mut i = 0;
    while i < b.len() {
        let boundary = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.');
        if boundary
            && (b[i].is_ascii_digit()
                || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit()))
        {
            let mut j = i + 1;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            if j + 2 < b.len() && b[j] == b'e' && b[j + 1] == b'-' && b[j + 2].is_ascii_digit() {
                let mut k = j + 2;
                while k < b.len() && b[k].is_ascii_digit() {
                    k += 1;
                }
                let exp: i32 = text[j + 2..k].parse().unwrap_or(0);
                if exp >= 11 {
                    out.push_str("<rounding>");
                    i = k;
                    continue;
                }
            }
        }
        out.push(b[i] as char);
        i += 1;
    }
    out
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
