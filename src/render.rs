//! Rendering of diagnostics with file:line:column and a caret (ariadne,
//! byte-indexed spans, no colour so that output is stable in tests and logs).

use ariadne::{Config, IndexType, Label, Report, ReportKind, Source};
use fdic_grammar::{Diagnostic, Severity};

/// Line and column (1-based, columns in characters) of a byte offset.
pub fn line_col(src: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(src.len());
    let before = &src[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Render one diagnostic as text.
pub fn render(path: &str, src: &str, d: &Diagnostic) -> String {
    let clamp = |s: usize| s.min(src.len());
    let (start, end) = (clamp(d.span.start), clamp(d.span.end.max(d.span.start)));
    let kind = match d.severity {
        Severity::Error => ReportKind::Error,
        Severity::Warning => ReportKind::Warning,
    };
    let (line, col) = line_col(src, start);
    let mut b = Report::build(kind, (path, start..end))
        .with_config(
            Config::default()
                .with_color(false)
                .with_index_type(IndexType::Byte),
        )
        .with_code(d.code.as_str())
        .with_message(format!("{} ({path}:{line}:{col})", d.message))
        .with_label(
            Label::new((path, start..end)).with_message(if d.label.is_empty() {
                d.message.clone()
            } else {
                d.label.clone()
            }),
        );
    for (sp, text) in &d.related {
        b = b.with_label(
            Label::new((path, clamp(sp.start)..clamp(sp.end.max(sp.start)))).with_message(text),
        );
    }
    if let Some(h) = &d.hint {
        b = b.with_help(h);
    }
    let mut buf = Vec::new();
    let _ = b.finish().write((path, Source::from(src)), &mut buf);
    String::from_utf8_lossy(&buf).into_owned()
}
