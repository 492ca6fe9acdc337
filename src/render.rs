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

/// Source lines longer than this are shown as an excerpt around the span.
pub const MAX_LINE_SHOWN: usize = 240;

/// Render one diagnostic as text.
pub fn render(path: &str, src: &str, d: &Diagnostic) -> String {
    let at = d.span.start.min(src.len());
    let line_start = src[..at].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[at..].find('\n').map_or(src.len(), |i| at + i);
    if line_end - line_start > MAX_LINE_SHOWN {
        return render_excerpt(path, src, d, line_start, line_end);
    }
    render_in(path, src, d, src, 0)
}

/// A long line: the diagnostic rendered on a window of it around the span
/// (the position in the message is still the file's).
fn render_excerpt(
    path: &str,
    src: &str,
    d: &Diagnostic,
    line_start: usize,
    line_end: usize,
) -> String {
    let half = MAX_LINE_SHOWN / 2;
    let floor = |mut i: usize| {
        while !src.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    let start = floor(
        d.span
            .start
            .min(src.len())
            .saturating_sub(half)
            .max(line_start),
    );
    let end = floor((d.span.end.max(d.span.start) + half).min(line_end));
    // Empty lines before the window keep the gutter's line number right.
    let line = src[..start].matches('\n').count();
    let text = format!("{}{}", "\n".repeat(line), &src[start..end]);
    render_in(path, src, d, &text, start - line)
}

fn render_in(path: &str, full: &str, d: &Diagnostic, src: &str, base: usize) -> String {
    let clamp = |s: usize| s.saturating_sub(base).min(src.len());
    let (start, end) = (clamp(d.span.start), clamp(d.span.end.max(d.span.start)));
    let kind = match d.severity {
        Severity::Error => ReportKind::Error,
        Severity::Warning => ReportKind::Warning,
    };
    let (line, col) = line_col(full, d.span.start);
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
    for (sp, text) in d
        .related
        .iter()
        .filter(|(sp, _)| sp.start >= base && sp.end <= base + src.len())
    {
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
