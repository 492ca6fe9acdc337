//! From text to [`ast::File`](crate::ast::File): the pest parse, then a walk
//! over the pairs that builds the AST, resolving operator precedence.

use crate::ast::*;
use crate::diag::{did_you_mean, Code, Diagnostic, Span};
use pest::iterators::Pair;
use pest::Parser;

#[derive(pest_derive::Parser)]
#[grammar = "ema.pest"]
struct EmaParser;

/// The statement keywords, for "did you mean".
pub const STATEMENT_KEYWORDS: &[&str] = &[
    "parameter",
    "state",
    "var",
    "input",
    "output",
    "fault",
    "let",
    "instance",
    "table",
    "operating_point",
    "trim",
];
/// The block keywords, for "did you mean".
pub const BLOCK_KEYWORDS: &[&str] = &["model", "linear", "transfer", "fdi"];
/// The statements of an FDI specification (suggestions for an unknown one;
/// where a missing `;` ends).
pub const FDI_STATEMENT_KEYWORDS: &[&str] = &[
    "tune",
    "weight",
    "approximate",
    "match",
    "combine",
    "at",
    "measured",
    "known",
    "disturbances",
    "faults",
    "noise",
    "signature",
    "detection",
    "poles",
    "stability_degree",
    "stability_margin",
    "reduce",
    "tolerance",
    "sample_time",
    "discretize",
    "design",
    "threshold",
    "persistence",
    "latch",
    "hysteresis",
    "evaluation",
];
/// The statements of a scenario.
pub const SCENARIO_STATEMENT_KEYWORDS: &[&str] = &[
    "extends",
    "initial",
    "duration",
    "integrator",
    "input",
    "fault",
    "noise",
    "quantization",
    "monitor",
    "measure",
    "uncertain",
    "seed",
    "start",
    "output_step",
];
/// The statements of a model set.
pub const MODELSET_STATEMENT_KEYWORDS: &[&str] =
    &["uncertain", "samples", "grid", "seed", "variant"];

/// Parse a whole file. On a syntax error, returns one diagnostic at the
/// furthest position the parser reached, listing what it expected there.
/// The deepest nesting of parentheses, brackets and braces accepted (the
/// parser is recursive; a deeper input is refused with E0003).
pub const MAX_NESTING: usize = 256;
/// The deepest expression accepted (operators and nesting, e.g. a sum of
/// more terms than this; every later pass is recursive).
pub const MAX_EXPR_DEPTH: usize = 1000;

thread_local! {
    /// Nesting of `expr` calls (only the outermost checks the depth).
    static EXPR_NESTING: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    /// The first expression deeper than [`MAX_EXPR_DEPTH`].
    static TOO_DEEP: std::cell::Cell<Option<(Span, usize)>> = const { std::cell::Cell::new(None) };
}

/// What a scan of the raw text finds (comments and strings skipped): the
/// first bracket that opens a level deeper than [`MAX_NESTING`], and the
/// start of a `/*` comment that is never closed.
#[derive(Default)]
struct RawScan {
    too_deep: Option<usize>,
    unterminated_comment: Option<usize>,
}

fn scan_raw(src: &str) -> RawScan {
    let b = src.as_bytes();
    let mut out = RawScan::default();
    let (mut i, mut depth) = (0, 0usize);
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let start = i;
                i += 2;
                while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                    i += 1;
                }
                if i + 1 >= b.len() {
                    out.unterminated_comment = Some(start);
                    return out;
                }
                i += 1;
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += 1;
                }
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING && out.too_deep.is_none() {
                    out.too_deep = Some(i);
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    out
}

/// The depth of an expression tree, without recursion.
fn expr_depth(e: &Expr) -> usize {
    let mut stack = vec![(e, 1usize)];
    let mut max = 0;
    while let Some((x, d)) = stack.pop() {
        max = max.max(d);
        match &x.kind {
            ExprKind::Neg(a) => stack.push((a, d + 1)),
            ExprKind::Binary(_, a, b) => {
                stack.push((a, d + 1));
                stack.push((b, d + 1));
            }
            ExprKind::Call { args, .. } => stack.extend(args.iter().map(|a| (a, d + 1))),
            ExprKind::Matrix(rows) => stack.extend(rows.iter().flatten().map(|a| (a, d + 1))),
            _ => {}
        }
    }
    max
}

pub fn parse(src: &str) -> Result<File, Diagnostic> {
    if let Some(at) = scan_raw(src).too_deep {
        return Err(Diagnostic::error(
            Code::TooDeep,
            Span::new(at, at + 1),
            format!("nested more than {MAX_NESTING} levels deep"),
        )
        .label("this bracket opens one level too many")
        .hint("flatten the expression (introduce `let` definitions or parameters)"));
    }
    TOO_DEEP.with(|t| t.set(None));
    let file = parse_file(src)?;
    if let Some((span, depth)) = TOO_DEEP.with(|t| t.take()) {
        return Err(Diagnostic::error(
            Code::TooDeep,
            span,
            format!("an expression {depth} levels deep (the limit is {MAX_EXPR_DEPTH})"),
        )
        .label("too deep")
        .hint("split a long sum or chain into `let` definitions"));
    }
    Ok(file)
}

/// A unit expression written alone, without brackets (`mm`, `N*m/rad`,
/// `1/s`, `-` for dimensionless): what a CSV header or a bank file carries.
/// Comments are not allowed in it.
pub fn parse_unit(text: &str) -> Result<UnitExpr, Diagnostic> {
    if text.contains("//") || text.contains("/*") {
        return Err(Diagnostic::error(
            Code::Syntax,
            Span::new(0, text.len()),
            format!("`{}` is not a unit", text.escape_debug()),
        ));
    }
    let mut pairs = EmaParser::parse(Rule::unit_text, text).map_err(|e| syntax_error(text, e))?;
    let p = pairs.next().expect("grammar: unit_text yields one pair");
    Ok(unit_expr(p))
}

/// Whether `text` is a name of the language (an identifier, or a dotted
/// path of identifiers such as `motor.i`), with nothing around it.
pub fn is_path(text: &str) -> bool {
    !text.contains("//")
        && !text.contains("/*")
        && text.trim() == text
        && !text.chars().any(char::is_whitespace)
        && EmaParser::parse(Rule::path_text, text).is_ok()
}

fn parse_file(src: &str) -> Result<File, Diagnostic> {
    let mut pairs = EmaParser::parse(Rule::file, src).map_err(|e| syntax_error(src, e))?;
    let file = pairs
        .next()
        .expect("grammar: file rule always yields one pair");
    let mut out = File::default();
    for p in file.into_inner() {
        match p.as_rule() {
            Rule::model_def | Rule::linear_def | Rule::transfer_def => out.blocks.push(block(p)),
            Rule::fdi_def => out.specs.push(fdi_spec(p)),
            Rule::scenario_def => out.scenarios.push(scenario(p)),
            Rule::modelset_def => out.modelsets.push(modelset(p)),
            Rule::unknown_item => {
                let span = span(&p);
                let word = ident(p.into_inner().next().expect("unknown_item has a word"));
                out.unknown.push(UnknownItem { word, span });
            }
            Rule::EOI => {}
            r => unreachable!("grammar: unexpected top-level rule {r:?}"),
        }
    }
    Ok(out)
}

fn span(p: &Pair<Rule>) -> Span {
    let s = p.as_span();
    Span::new(s.start(), s.end())
}

fn describe(rule: &Rule) -> Option<&'static str> {
    use Rule::*;
    Some(match rule {
        ident | path => "a name",
        number | real | quantity | imag | num_rows => "a number",
        expr | paren | call | matrix => "an expression",
        unit => "a unit in brackets",
        unit_expr | unit_factor | unit_name | unit_one | unit_none => "a unit",
        add | sub | mul | div | pow => "an operator",
        doc | doc_text => "a doc string",
        body => "`{`",
        kw_model | kw_linear | kw_transfer | model_def | linear_def | transfer_def => {
            "a block (`model`, `linear` or `transfer`)"
        }
        param_decl | state_decl | var_decl | input_decl | output_decl | fault_decl | let_decl
        | instance_decl | table_decl | oppoint_decl | trim_decl | equation | unknown_stmt
        | kw_parameter | kw_state | kw_var | kw_input | kw_output | kw_fault | kw_let
        | kw_instance | kw_table | kw_operating_point | kw_trim => "a statement",
        assign | fix_stmt | free_stmt | kw_fix | kw_free => "an assignment",
        named_arg => "`name = value`",
        table_row => "a table row `x = [...]`",
        EOI => "end of file",
        unknown_item => "a block",
        _ => return None,
    })
}

fn syntax_error(src: &str, e: pest::error::Error<Rule>) -> Diagnostic {
    if let Some(at) = scan_raw(src).unterminated_comment {
        return Diagnostic::error(
            Code::Syntax,
            Span::new(at, at + 2),
            "syntax error: a `/*` comment is never closed",
        )
        .label("this comment runs to the end of the file")
        .hint("close it with `*/`");
    }
    let pos = match e.location {
        pest::error::InputLocation::Pos(p) => p,
        pest::error::InputLocation::Span((s, _)) => s,
    };
    let end = next_token_end(src, pos);
    let found = if pos >= src.len() {
        "end of file".to_string()
    } else {
        format!("`{}`", &src[pos..end])
    };
    let mut expected: Vec<&str> = match &e.variant {
        pest::error::ErrorVariant::ParsingError { positives, .. } => {
            positives.iter().filter_map(describe).collect()
        }
        pest::error::ErrorVariant::CustomError { .. } => vec![],
    };
    expected.sort_unstable();
    expected.dedup();
    let what = match expected.len() {
        0 => "something else".to_string(),
        1 => expected[0].to_string(),
        _ => {
            let (last, rest) = expected.split_last().expect("non-empty");
            format!("{} or {}", rest.join(", "), last)
        }
    };
    if let Some(at) = missing_semicolon(src, pos) {
        // The statement before this line has no `;`: say so where it ends.
        let line = src[..at].matches('\n').count() + 1;
        return Diagnostic::error(
            Code::Syntax,
            Span::new(at.saturating_sub(1), at),
            format!("syntax error: expected `;` at the end of the statement on line {line}"),
        )
        .label("the statement ends here")
        .hint(format!(
            "add `;` here; the next line starts a new statement (found {found} there)"
        ));
    }
    let mut d = Diagnostic::error(
        Code::Syntax,
        Span::new(pos, end.max(pos)),
        format!("syntax error: expected {what}, found {found}"),
    )
    .label(format!("expected {what} here"));
    let stmt_start = src[..pos.min(src.len())]
        .rfind([';', '{', '}'])
        .map_or(0, |i| i + 1);
    let stmt = src[stmt_start..pos.min(src.len())].trim_start();
    if src[pos.min(src.len())..].starts_with('[')
        && (stmt.starts_with("input") || stmt.starts_with("fault"))
        && stmt.contains(':')
    {
        d = d.hint("the unit goes before the role: `input U [V] : control;`");
    } else if src[pos.min(src.len())..].starts_with('μ') {
        d = d.hint("the micro prefix is `µ` (U+00B5, the micro sign) or `u`, not the Greek letter `μ` (U+03BC): e.g. `[µm]` or `[um]`");
    } else if let Some(k) = misspelt_keyword(stmt) {
        d = d.hint(format!("did you mean `{k}`?"));
    } else if in_matrix_without_comma(src, stmt_start, pos) {
        d = d.hint("matrix entries are separated by `,` and rows by `;` (not by spaces, as in MATLAB): e.g. `[1, 0, 1; 0, 1, 1]`");
    } else if let Some(h) = syntax_hint(src, pos, &expected) {
        d = d.hint(h);
    }
    d
}

/// The statement so far is one word close to a statement keyword of some
/// block (`signatur [1, 1];`): that keyword.
fn misspelt_keyword(stmt: &str) -> Option<&'static str> {
    let word = stmt.trim();
    if word.is_empty() || !word.chars().all(|c| c.is_alphanumeric() || c == '_') {
        return None;
    }
    let all = [
        STATEMENT_KEYWORDS,
        BLOCK_KEYWORDS,
        FDI_STATEMENT_KEYWORDS,
        SCENARIO_STATEMENT_KEYWORDS,
        MODELSET_STATEMENT_KEYWORDS,
    ];
    if all.iter().any(|ws| ws.contains(&word)) {
        return None;
    }
    did_you_mean(word, all.iter().flat_map(|ws| ws.iter().copied())).and_then(|k| {
        all.iter()
            .flat_map(|ws| ws.iter().copied())
            .find(|w| *w == k)
    })
}

/// The parse stopped inside an open matrix `[` (not a unit: that follows a
/// name or number) at an entry that follows another entry after a blank:
/// MATLAB's space-separated `[1 0 1]`.
fn in_matrix_without_comma(src: &str, stmt_start: usize, pos: usize) -> bool {
    let pos = pos.min(src.len());
    let text = &src[stmt_start..pos];
    let Some(open) = text.rfind('[') else {
        return false;
    };
    if text[open..].contains(']') {
        return false;
    }
    let lead = text[..open].trim_end();
    if lead.ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ')')
        && !lead.ends_with("signature")
        && !lead.ends_with("match")
        && !lead.ends_with("combine")
        && !lead.ends_with("check")
    {
        return false;
    }
    let before = &src[..pos];
    let next = src[pos..].chars().next();
    before.ends_with([' ', '\t'])
        && before
            .trim_end()
            .ends_with(|c: char| c.is_alphanumeric() || c == ')' || c == '.')
        && next.is_some_and(|c| c.is_alphanumeric() || c == '-' || c == '+' || c == '(' || c == '.')
}

fn next_token_end(src: &str, pos: usize) -> usize {
    if pos >= src.len() {
        return src.len();
    }
    let rest = &src[pos..];
    let mut it = rest.char_indices();
    let Some((_, c0)) = it.next() else { return pos };
    if c0.is_alphanumeric() || c0 == '_' {
        let n = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.'))
            .unwrap_or(rest.len());
        pos + n
    } else {
        pos + c0.len_utf8()
    }
}

/// Where a `;` is missing when the parse fails at the first token of a line
/// that starts a statement (a statement keyword or `name =`... a name at
/// the start of a line) after a line that does not end one: the end of the
/// previous line's last token.
fn missing_semicolon(src: &str, pos: usize) -> Option<usize> {
    let pos = pos.min(src.len());
    let line_start = src[..pos].rfind('\n').map_or(0, |i| i + 1);
    if !src[line_start..pos].trim().is_empty() {
        return None;
    }
    let before = src[..pos].trim_end();
    if before.is_empty()
        || before.ends_with([';', '{', '}', ',', '(', '[', '=', '+', '-', '*', '/', '^'])
    {
        return None;
    }
    // The previous line is code, not a comment.
    let prev_start = before.rfind('\n').map_or(0, |i| i + 1);
    if before[prev_start..].trim_start().starts_with("//") || before.ends_with("*/") {
        return None;
    }
    let end = next_token_end(src, pos);
    let word = &src[pos..end];
    let starts_statement = ["der", "}", "scenario", "modelset"].contains(&word)
        || [
            STATEMENT_KEYWORDS,
            BLOCK_KEYWORDS,
            FDI_STATEMENT_KEYWORDS,
            SCENARIO_STATEMENT_KEYWORDS,
            MODELSET_STATEMENT_KEYWORDS,
        ]
        .iter()
        .any(|ws| ws.contains(&word));
    starts_statement.then_some(before.len())
}

fn syntax_hint(src: &str, pos: usize, expected: &[&str]) -> Option<String> {
    let before = src[..pos.min(src.len())].trim_end();
    // At the first token of a line, after a line that does not end a statement.
    let line_start = src[..pos.min(src.len())].rfind('\n').map_or(0, |i| i + 1);
    if src[line_start..pos.min(src.len())].trim().is_empty()
        && !before.is_empty()
        && !before.ends_with([';', '{', '}', ',', '(', '['])
    {
        let line = before.matches('\n').count() + 1;
        return Some(format!("is a `;` missing at the end of line {line}?"));
    }
    if expected.contains(&"an operator")
        && (before.ends_with(|c: char| c.is_alphanumeric() || c == ')'))
    {
        let line_end = before.rfind('\n').map_or(0, |i| i + 1);
        let line = &before[line_end..];
        if !line.trim_end().ends_with(';') && !line.trim().is_empty() {
            return Some(
                "a statement ends with `;`; is one missing at the end of the previous line?".into(),
            );
        }
    }
    if pos < src.len() {
        let end = next_token_end(src, pos);
        let word = &src[pos..end];
        if let Some(k) = did_you_mean(
            word,
            STATEMENT_KEYWORDS.iter().chain(BLOCK_KEYWORDS).copied(),
        ) {
            if k != word {
                return Some(format!("did you mean `{k}`?"));
            }
        }
    }
    None
}

fn is_keyword(r: Rule) -> bool {
    use Rule::*;
    matches!(
        r,
        kw_model
            | kw_linear
            | kw_transfer
            | kw_parameter
            | kw_state
            | kw_var
            | kw_input
            | kw_output
            | kw_fault
            | kw_let
            | kw_instance
            | kw_table
            | kw_operating_point
            | kw_trim
            | kw_fix
            | kw_free
    )
}

fn ident(p: Pair<Rule>) -> Ident {
    Ident {
        name: p.as_str().to_string(),
        span: span(&p),
    }
}

fn doc_of(p: Pair<Rule>) -> String {
    p.into_inner()
        .next()
        .map(|t| t.as_str().to_string())
        .unwrap_or_default()
}

fn path(p: Pair<Rule>) -> Path {
    let sp = span(&p);
    Path {
        parts: p.into_inner().map(ident).collect(),
        span: sp,
    }
}

/// The parts of `KEYWORD NAME for MODEL "doc" { items }` (FDI
/// specifications and scenarios): name, model, doc, items, span.
fn for_block<T>(
    p: Pair<Rule>,
    what: &str,
    item: fn(Pair<Rule>) -> T,
) -> (Ident, Ident, Option<String>, Vec<T>, Span) {
    let sp = span(&p);
    let mut idents = Vec::new();
    let mut doc = None;
    let mut items = Vec::new();
    for c in p.into_inner() {
        match c.as_rule() {
            Rule::ident => idents.push(ident(c)),
            Rule::doc => doc = Some(doc_of(c)),
            Rule::kw_fdi | Rule::kw_scenario | Rule::kw_modelset | Rule::kw_for => {}
            _ => items.push(item(c)),
        }
    }
    let model = idents
        .pop()
        .unwrap_or_else(|| panic!("grammar: {what} has a model name"));
    let name = idents
        .pop()
        .unwrap_or_else(|| panic!("grammar: {what} has a name"));
    (name, model, doc, items, sp)
}

fn fdi_spec(p: Pair<Rule>) -> FdiSpec {
    let (name, model, doc, items, span) = for_block(p, "fdi", fdi_item);
    FdiSpec {
        name,
        model,
        doc,
        items,
        span,
    }
}

fn fdi_item(p: Pair<Rule>) -> FdiItem {
    let sp = span(&p);
    let rule = p.as_rule();
    let mut inner: Vec<Pair<Rule>> = p.into_inner().collect();
    let exprs = |v: &[Pair<Rule>]| -> Vec<Expr> {
        v.iter()
            .filter(|c| c.as_rule() == Rule::expr)
            .cloned()
            .map(expr)
            .collect()
    };
    let kind = match rule {
        Rule::fdi_at => FdiItemKind::At(ident(inner.pop().expect("grammar: at NAME"))),
        Rule::fdi_list => {
            let kind = match inner[0].as_str() {
                "measured" => FdiList::Measured,
                "known" => FdiList::Known,
                "disturbances" => FdiList::Disturbances,
                "faults" => FdiList::Faults,
                _ => FdiList::Noise,
            };
            let names = inner[1].clone().into_inner().map(ident).collect();
            FdiItemKind::List(kind, names)
        }
        Rule::fdi_signature => {
            let c = inner.pop().expect("grammar: signature value");
            let check = inner.iter().any(|x| x.as_rule() == Rule::sig_check);
            let spec = match c.as_rule() {
                Rule::sig_identity => SignatureSpec::Identity,
                Rule::sig_achievable => SignatureSpec::Achievable,
                _ => SignatureSpec::Matrix(Expr {
                    span: span(&c),
                    kind: matrix_kind(c),
                }),
            };
            FdiItemKind::Signature(spec, check)
        }
        Rule::fdi_detection => {
            let c = inner.pop().expect("grammar: detection kind");
            if c.as_rule() == Rule::det_weak {
                FdiItemKind::Detection(None)
            } else {
                let v: Vec<Pair<Rule>> = c.into_inner().collect();
                FdiItemKind::Detection(Some(exprs(&v)))
            }
        }
        Rule::fdi_poles => FdiItemKind::Poles(exprs(&inner)),
        Rule::fdi_sdeg => FdiItemKind::StabilityDegree(exprs(&inner).remove(0)),
        Rule::fdi_smarg => FdiItemKind::StabilityMargin(exprs(&inner).remove(0)),
        Rule::fdi_reduce => {
            let c = inner.pop().expect("grammar: reduce kind");
            let is_order = c.as_rule() == Rule::red_order;
            let v: Vec<Pair<Rule>> = c.into_inner().collect();
            let e = exprs(&v).remove(0);
            if is_order {
                FdiItemKind::Reduce {
                    order: Some(e),
                    tol: None,
                }
            } else {
                FdiItemKind::Reduce {
                    order: None,
                    tol: Some(e),
                }
            }
        }
        Rule::fdi_tolerance => FdiItemKind::Tolerance(
            inner
                .iter()
                .filter(|c| c.as_rule() == Rule::tol_setting)
                .map(|c| {
                    let parts: Vec<Pair<'_, Rule>> = c.clone().into_inner().collect();
                    let name = parts
                        .iter()
                        .find(|c| c.as_rule() == Rule::ident)
                        .cloned()
                        .map(ident)
                        .expect("grammar: tolerance name");
                    let word = parts
                        .iter()
                        .find(|c| c.as_rule() == Rule::rank_word)
                        .cloned()
                        .map(ident);
                    let value = exprs(&parts).into_iter().next();
                    ToleranceSetting { name, value, word }
                })
                .collect(),
        ),
        Rule::fdi_sample_time => FdiItemKind::SampleTime(exprs(&inner).remove(0)),
        Rule::fdi_discretize => {
            let c = inner.pop().expect("grammar: discretization method");
            if c.as_rule() == Rule::disc_zoh {
                FdiItemKind::Discretize(None)
            } else {
                let v: Vec<Pair<Rule>> = c.into_inner().collect();
                FdiItemKind::Discretize(Some(exprs(&v).into_iter().next()))
            }
        }
        Rule::fdi_design => FdiItemKind::Design(ident(inner.pop().expect("grammar: design word"))),
        Rule::fdi_threshold => FdiItemKind::Threshold(exprs(&inner)),
        Rule::fdi_persistence => FdiItemKind::Persistence(exprs(&inner).remove(0)),
        Rule::fdi_latch => FdiItemKind::Latch,
        Rule::fdi_hysteresis => FdiItemKind::Hysteresis(exprs(&inner).remove(0)),
        Rule::fdi_evaluation => FdiItemKind::Evaluation(
            inner
                .into_iter()
                .filter(|c| c.as_rule() == Rule::eval_param)
                .map(|c| {
                    let mut it = c.into_inner();
                    let name = ident(it.next().expect("grammar: evaluation parameter"));
                    let value = expr(it.next().expect("grammar: evaluation value"));
                    (name, value)
                })
                .collect(),
        ),
        Rule::fdi_tune => {
            let set = inner.iter().find(|c| c.as_rule() == Rule::ident).cloned();
            FdiItemKind::Tune(
                ident(set.expect("grammar: tune over SET")),
                named_values(&inner),
            )
        }
        Rule::fdi_approximate => FdiItemKind::Approximate(
            inner.iter().any(|c| c.as_rule() == Rule::approx_optimal),
            named_values(&inner),
        ),
        Rule::fdi_match => {
            let c = inner.pop().expect("grammar: match matrix");
            if c.as_rule() == Rule::ident {
                FdiItemKind::MatchBlock(ident(c))
            } else {
                FdiItemKind::Match(Expr {
                    span: span(&c),
                    kind: matrix_kind(c),
                })
            }
        }
        Rule::fdi_combine => {
            let c = inner.pop().expect("grammar: combine matrix");
            FdiItemKind::Combine(Expr {
                span: span(&c),
                kind: matrix_kind(c),
            })
        }
        Rule::fdi_weight => {
            let name = inner.iter().find(|c| c.as_rule() == Rule::ident).cloned();
            FdiItemKind::Weight(
                ident(name.expect("grammar: weight NAME")),
                exprs(&inner).remove(0),
            )
        }
        _ => FdiItemKind::Unknown(ident(inner.remove(0))),
    };
    FdiItem { kind, span: sp }
}

/// The `name = value` parameters among a statement's parts.
fn named_values(inner: &[Pair<'_, Rule>]) -> Vec<(Ident, Expr)> {
    inner
        .iter()
        .filter(|c| c.as_rule() == Rule::eval_param)
        .cloned()
        .map(named_value)
        .collect()
}

/// `name = value` (an `eval_param`).
fn named_value(c: Pair<Rule>) -> (Ident, Expr) {
    let mut it = c.into_inner();
    let name = ident(it.next().expect("grammar: parameter name"));
    let value = expr(it.next().expect("grammar: parameter value"));
    (name, value)
}

/// A statement's operands: its children without the keywords (which are
/// rules of their own).
fn operands(p: Pair<Rule>) -> Vec<Pair<Rule>> {
    p.into_inner()
        .filter(|c| !format!("{:?}", c.as_rule()).starts_with("kw_"))
        .collect()
}

/// The first expression among a statement's operands.
fn first_expr(v: &[Pair<Rule>], block: &str) -> Expr {
    expr(
        v.iter()
            .find(|c| c.as_rule() == Rule::expr)
            .cloned()
            .unwrap_or_else(|| panic!("grammar: {block} statement has an expression")),
    )
}

fn modelset(p: Pair<Rule>) -> ModelSet {
    let (name, model, doc, items, span) = for_block(p, "modelset", modelset_item);
    ModelSet {
        name,
        model,
        doc,
        items,
        span,
    }
}

fn modelset_item(p: Pair<Rule>) -> ModelSetItem {
    let sp = span(&p);
    let rule = p.as_rule();
    let inner = operands(p);
    let first_expr = |v: &[Pair<Rule>]| first_expr(v, "model set");
    let path_of = |c: &Pair<Rule>| path(c.clone());
    let kind = match rule {
        Rule::scn_uncertain => ModelSetItemKind::Uncertain(path_of(&inner[0]), first_expr(&inner)),
        Rule::ms_samples => ModelSetItemKind::Samples(first_expr(&inner)),
        Rule::ms_grid => ModelSetItemKind::Grid(first_expr(&inner)),
        Rule::scn_seed => ModelSetItemKind::Seed(first_expr(&inner)),
        Rule::ms_variant => {
            let mut name = None;
            let mut doc = None;
            let mut values = Vec::new();
            let mut unknown = Vec::new();
            for c in inner {
                match c.as_rule() {
                    Rule::ident => name = Some(ident(c)),
                    Rule::doc => doc = Some(doc_of(c)),
                    Rule::assign => {
                        let v: Vec<Pair<Rule>> = c.into_inner().collect();
                        values.push((path(v[0].clone()), expr(v[1].clone())));
                    }
                    Rule::unknown_stmt => {
                        unknown.push(ident(c.into_inner().next().expect("grammar: a word")))
                    }
                    _ => {}
                }
            }
            ModelSetItemKind::Variant {
                name: name.expect("grammar: variant NAME"),
                doc,
                values,
                unknown,
            }
        }
        _ => ModelSetItemKind::Unknown(ident(inner[0].clone())),
    };
    ModelSetItem { kind, span: sp }
}

fn scenario(p: Pair<Rule>) -> Scenario {
    let (name, model, doc, items, span) = for_block(p, "scenario", scenario_item);
    Scenario {
        name,
        model,
        doc,
        items,
        span,
    }
}

fn scenario_item(p: Pair<Rule>) -> ScenarioItem {
    let sp = span(&p);
    let rule = p.as_rule();
    let inner = operands(p);
    let first_expr = |v: &[Pair<Rule>]| first_expr(v, "scenario");
    let path_of = |c: &Pair<Rule>| path(c.clone());
    let kind = match rule {
        Rule::scn_duration => ScenarioItemKind::Duration(first_expr(&inner)),
        Rule::scn_integrator => ScenarioItemKind::Integrator(
            ident(inner[0].clone()),
            inner[1..]
                .iter()
                .map(|c| {
                    let mut it = c.clone().into_inner();
                    let name = ident(it.next().expect("grammar: integrator option"));
                    let value = expr(it.next().expect("grammar: integrator option value"));
                    (name, value)
                })
                .collect(),
        ),
        Rule::scn_input => match inner.iter().find(|c| c.as_rule() == Rule::scn_recorded) {
            Some(rec) => {
                let docs: Vec<String> = rec
                    .clone()
                    .into_inner()
                    .filter(|c| c.as_rule() == Rule::doc)
                    .map(doc_of)
                    .collect();
                ScenarioItemKind::InputRecorded(
                    path_of(&inner[0]),
                    docs[0].clone(),
                    docs.get(1).cloned(),
                    span(rec),
                )
            }
            None => ScenarioItemKind::Input(path_of(&inner[0]), first_expr(&inner)),
        },
        Rule::scn_fault => {
            let exprs: Vec<Expr> = inner
                .iter()
                .filter(|c| c.as_rule() == Rule::expr)
                .cloned()
                .map(expr)
                .collect();
            let (at, args) = exprs.split_last().expect("grammar: fault has `at`");
            ScenarioItemKind::Fault {
                target: path_of(&inner[0]),
                kind: ident(inner[1].clone()),
                args: args.to_vec(),
                at: at.clone(),
            }
        }
        Rule::scn_noise => ScenarioItemKind::Noise(path_of(&inner[0]), first_expr(&inner)),
        Rule::scn_quantization => {
            ScenarioItemKind::Quantization(path_of(&inner[0]), first_expr(&inner))
        }
        Rule::scn_monitor => ScenarioItemKind::Monitor(ident(inner[0].clone())),
        Rule::scn_measure => ScenarioItemKind::Measure(ident(inner[0].clone()), path_of(&inner[1])),
        Rule::scn_uncertain => ScenarioItemKind::Uncertain(path_of(&inner[0]), first_expr(&inner)),
        Rule::scn_seed => ScenarioItemKind::Seed(first_expr(&inner)),
        Rule::scn_start => ScenarioItemKind::Start(ident(inner[0].clone())),
        Rule::scn_sample => ScenarioItemKind::OutputStep(first_expr(&inner)),
        Rule::scn_extends => ScenarioItemKind::Extends(ident(inner[0].clone())),
        Rule::scn_initial => ScenarioItemKind::Initial(path_of(&inner[0]), first_expr(&inner)),
        _ => ScenarioItemKind::Unknown(ident(inner[0].clone())),
    };
    ScenarioItem { kind, span: sp }
}

fn compose(p: Pair<Rule>) -> Compose {
    let sp = span(&p);
    let mut it = p.into_inner();
    let op = ident(it.next().expect("grammar: composition operator"));
    let args = it
        .map(|a| match a.as_rule() {
            Rule::compose => ComposeArg::Nested(compose(a)),
            Rule::compose_sign => ComposeArg::Sign(
                if a.as_str().starts_with('-') {
                    -1.0
                } else {
                    1.0
                },
                span(&a),
            ),
            _ => ComposeArg::Block(ident(a)),
        })
        .collect();
    Compose { op, args, span: sp }
}

fn matrix_kind(p: Pair<Rule>) -> ExprKind {
    let mut rows = Vec::new();
    for r in p.into_inner() {
        if r.as_rule() == Rule::num_rows {
            rows.extend(numeric_rows(&r));
        } else {
            rows.push(r.into_inner().map(expr).collect());
        }
    }
    ExprKind::Matrix(rows)
}

/// The rows of a `num_rows` token: the expressions `mrow` would give
/// (`-x` a negation of the number `x`, `+x` the number), with their spans.
fn numeric_rows(p: &Pair<Rule>) -> Vec<Vec<Expr>> {
    let base = p.as_span().start();
    let text = p.as_str();
    let mut rows = vec![Vec::new()];
    let mut at = 0;
    for piece in text.split_inclusive([',', ';']) {
        let (body, sep) = match piece.as_bytes().last() {
            Some(b',') | Some(b';') => {
                (&piece[..piece.len() - 1], piece.as_bytes().last().copied())
            }
            _ => (piece, None),
        };
        let lead = body.len() - body.trim_start().len();
        let entry = body.trim();
        let start = base + at + lead;
        let (sign, digits) = match entry.as_bytes().first() {
            Some(b'-') => (Some(true), &entry[1..]),
            Some(b'+') => (Some(false), &entry[1..]),
            _ => (None, entry),
        };
        let nstart = start + usize::from(sign.is_some());
        let number = Expr {
            kind: ExprKind::Number {
                value: digits.parse().unwrap_or(f64::NAN),
                unit: None,
            },
            span: Span::new(nstart, nstart + digits.len()),
        };
        let e = match sign {
            Some(true) => Expr {
                kind: ExprKind::Neg(Box::new(number)),
                span: Span::new(start, start + entry.len()),
            },
            Some(false) => Expr {
                span: Span::new(start, start + entry.len()),
                ..number
            },
            None => number,
        };
        rows.last_mut().expect("a row").push(e);
        if sep == Some(b';') {
            rows.push(Vec::new());
        }
        at += piece.len();
    }
    rows
}

fn block(p: Pair<Rule>) -> Block {
    let kind = match p.as_rule() {
        Rule::model_def => BlockKind::Model,
        Rule::linear_def => BlockKind::Linear,
        _ => BlockKind::Transfer,
    };
    let sp = span(&p);
    let mut name = None;
    let mut variable = None;
    let mut args = Vec::new();
    let mut doc = None;
    let mut stmts = Vec::new();
    for c in p.into_inner() {
        match c.as_rule() {
            Rule::ident if name.is_none() => name = Some(ident(c)),
            Rule::ident => variable = Some(ident(c)),
            Rule::named_arg => args.push(named_arg(c)),
            Rule::doc => doc = Some(doc_of(c)),
            Rule::body => stmts = c.into_inner().map(stmt).collect(),
            _ => {}
        }
    }
    Block {
        kind,
        name: name.expect("block has a name"),
        doc,
        variable,
        args,
        stmts,
        span: sp,
    }
}

fn named_arg(p: Pair<Rule>) -> NamedArg {
    let mut it = p.into_inner();
    let name = ident(it.next().expect("named_arg name"));
    let value = expr(it.next().expect("named_arg value"));
    NamedArg { name, value }
}

fn stmt(p: Pair<Rule>) -> Stmt {
    let sp = span(&p);
    let rule = p.as_rule();
    let mut inner: Vec<Pair<Rule>> = p.into_inner().collect();
    // Drop keyword tokens; keep the rest in order.
    inner.retain(|c| !is_keyword(c.as_rule()));
    let mut unit = None;
    let mut doc = None;
    let mut rest = Vec::new();
    for c in inner {
        match c.as_rule() {
            Rule::unit => unit = Some(unit_expr(c)),
            Rule::doc => doc = Some(doc_of(c)),
            _ => rest.push(c),
        }
    }
    let mut it = rest.into_iter();
    let kind = match rule {
        Rule::param_decl => StmtKind::Parameter {
            name: ident(it.next().expect("name")),
            unit,
            value: expr(it.next().expect("value")),
            doc,
        },
        Rule::state_decl | Rule::var_decl | Rule::input_decl | Rule::output_decl => {
            let names = it.next().expect("names").into_inner().map(ident).collect();
            let mut role = None;
            let mut value = None;
            for c in it {
                match c.as_rule() {
                    Rule::ident | Rule::role_name => role = Some(ident(c)),
                    Rule::expr => value = Some(expr(c)),
                    _ => {}
                }
            }
            let kind = match rule {
                Rule::state_decl => SignalKind::State,
                Rule::var_decl => SignalKind::Var,
                Rule::input_decl => SignalKind::Input,
                _ => SignalKind::Output,
            };
            StmtKind::Signal {
                kind,
                names,
                unit,
                role,
                value,
                doc,
            }
        }
        Rule::fault_decl => StmtKind::Fault {
            name: ident(it.next().expect("name")),
            unit,
            kind: ident(it.next().expect("kind")),
            target: path(it.next().expect("target")),
            doc,
        },
        Rule::let_decl => StmtKind::Let {
            name: ident(it.next().expect("name")),
            value: expr(it.next().expect("value")),
        },
        Rule::instance_decl => {
            let name = ident(it.next().expect("name"));
            let target = it.next().expect("model or composition");
            if target.as_rule() == Rule::compose {
                let c = compose(target);
                StmtKind::Instance {
                    name,
                    model: c.op.clone(),
                    overrides: Vec::new(),
                    compose: Some(c),
                    doc,
                }
            } else {
                StmtKind::Instance {
                    name,
                    model: ident(target),
                    overrides: it.map(named_arg).collect(),
                    compose: None,
                    doc,
                }
            }
        }
        Rule::table_decl => {
            let name = ident(it.next().expect("name"));
            let rows = it.map(table_row).collect();
            StmtKind::Table { name, rows, doc }
        }
        Rule::oppoint_decl | Rule::trim_decl => {
            let name = ident(it.next().expect("name"));
            let entries = it.filter_map(trim_entry).collect();
            if rule == Rule::oppoint_decl {
                StmtKind::OperatingPoint { name, entries, doc }
            } else {
                StmtKind::Trim { name, entries, doc }
            }
        }
        Rule::equation => StmtKind::Equation {
            lhs: expr(it.next().expect("lhs")),
            rhs: expr(it.next().expect("rhs")),
        },
        Rule::unknown_stmt => StmtKind::Unknown {
            word: ident(it.next().expect("word")),
        },
        r => unreachable!("grammar: unexpected statement rule {r:?}"),
    };
    Stmt { kind, span: sp }
}

fn table_row(p: Pair<Rule>) -> TableRow {
    let sp = span(&p);
    let mut it = p.into_inner();
    let name = ident(it.next().expect("row name"));
    let mut values = Vec::new();
    let mut unit = None;
    for c in it {
        match c.as_rule() {
            Rule::expr => values.push(expr(c)),
            Rule::unit => unit = Some(unit_expr(c)),
            _ => {}
        }
    }
    TableRow {
        name,
        values,
        unit,
        span: sp,
    }
}

fn trim_entry(p: Pair<Rule>) -> Option<TrimEntry> {
    let rule = p.as_rule();
    let mut it = p.into_inner().filter(|c| !is_keyword(c.as_rule()));
    match rule {
        Rule::assign => Some(TrimEntry::Set(path(it.next()?), expr(it.next()?))),
        Rule::fix_stmt => Some(TrimEntry::Fix(path(it.next()?), expr(it.next()?))),
        Rule::free_stmt => {
            let pth = path(it.next()?);
            Some(TrimEntry::Free(pth, it.next().map(expr)))
        }
        Rule::unknown_stmt => Some(TrimEntry::Unknown(ident(it.next()?))),
        _ => None,
    }
}

fn unit_expr(p: Pair<Rule>) -> UnitExpr {
    let sp = span(&p);
    let mut factors = Vec::new();
    if let Some(inner) = p.into_inner().next() {
        if inner.as_rule() == Rule::unit_expr {
            collect_unit(inner, 1, &mut factors);
        }
    }
    UnitExpr { factors, span: sp }
}

fn collect_unit(p: Pair<Rule>, sign: i32, out: &mut Vec<(String, i32, Span)>) {
    let mut s = sign;
    for c in p.into_inner() {
        match c.as_rule() {
            Rule::unit_mul => s = sign,
            Rule::unit_div => s = -sign,
            Rule::unit_factor => {
                let mut it = c.into_inner();
                let base = it.next().expect("unit base");
                let exp: i32 = it.next().map_or(1, |e| e.as_str().parse().unwrap_or(1));
                match base.as_rule() {
                    Rule::unit_expr => collect_unit(base, s * exp, out),
                    Rule::unit_one => {}
                    _ => out.push((base.as_str().to_string(), s * exp, span(&base))),
                }
            }
            _ => {}
        }
    }
}

/// Operator precedence: (left binding power, right binding power).
fn binding(op: BinOp) -> (u8, u8) {
    match op {
        BinOp::Add | BinOp::Sub => (1, 2),
        BinOp::Mul | BinOp::Div => (3, 4),
        BinOp::Pow => (8, 7), // right associative, tighter than unary minus
    }
}
const PREFIX_BP: u8 = 5;

enum Tok<'i> {
    Prefix(bool, Span),
    Primary(Pair<'i, Rule>),
    Infix(BinOp),
}

fn expr(p: Pair<Rule>) -> Expr {
    let outer = EXPR_NESTING.with(|n| {
        n.set(n.get() + 1);
        n.get() == 1
    });
    let e = expr_inner(p);
    EXPR_NESTING.with(|n| n.set(n.get() - 1));
    if outer && TOO_DEEP.with(|t| t.get().is_none()) {
        let d = expr_depth(&e);
        if d > MAX_EXPR_DEPTH {
            TOO_DEEP.with(|t| t.set(Some((e.span, d))));
        }
    }
    e
}

fn expr_inner(p: Pair<Rule>) -> Expr {
    let toks: Vec<Tok> = p
        .into_inner()
        .map(|c| match c.as_rule() {
            Rule::neg => Tok::Prefix(true, span(&c)),
            Rule::pos => Tok::Prefix(false, span(&c)),
            Rule::add => Tok::Infix(BinOp::Add),
            Rule::sub => Tok::Infix(BinOp::Sub),
            Rule::mul => Tok::Infix(BinOp::Mul),
            Rule::div => Tok::Infix(BinOp::Div),
            Rule::pow => Tok::Infix(BinOp::Pow),
            _ => Tok::Primary(c),
        })
        .collect();
    let mut it = toks.into_iter().peekable();
    pratt(&mut it, 0)
}

fn pratt<'i, I: Iterator<Item = Tok<'i>>>(it: &mut std::iter::Peekable<I>, min_bp: u8) -> Expr {
    let mut lhs = match it.next().expect("expression operand") {
        Tok::Prefix(neg, sp) => {
            let operand = pratt(it, PREFIX_BP);
            let span = sp.join(operand.span);
            if neg {
                Expr {
                    kind: ExprKind::Neg(Box::new(operand)),
                    span,
                }
            } else {
                Expr { span, ..operand }
            }
        }
        Tok::Primary(p) => primary(p),
        Tok::Infix(_) => unreachable!("grammar: infix operator at operand position"),
    };
    while let Some(Tok::Infix(op)) = it.peek() {
        let op = *op;
        let (lbp, rbp) = binding(op);
        if lbp < min_bp {
            break;
        }
        it.next();
        let rhs = pratt(it, rbp);
        let span = lhs.span.join(rhs.span);
        lhs = Expr {
            kind: ExprKind::Binary(op, Box::new(lhs), Box::new(rhs)),
            span,
        };
    }
    lhs
}

fn primary(p: Pair<Rule>) -> Expr {
    let mut sp = span(&p);
    let kind = match p.as_rule() {
        Rule::quantity => {
            // The span ends with the number or its unit, not with the
            // blanks the sequence skipped looking for a unit.
            if let Some(last) = p.clone().into_inner().last() {
                sp.end = last.as_span().end();
            }
            let mut it = p.into_inner();
            let num = it.next().expect("number");
            let value: f64 = num.as_str().parse().unwrap_or(f64::NAN);
            ExprKind::Number {
                value,
                unit: it.next().map(unit_expr),
            }
        }
        Rule::imag => {
            let num = p.into_inner().next().expect("number");
            ExprKind::Imag(num.as_str().parse().unwrap_or(f64::NAN))
        }
        Rule::path => ExprKind::Name(path(p)),
        Rule::paren => return expr(p.into_inner().next().expect("paren expr")).with_span(sp),
        Rule::call => {
            let mut it = p.into_inner();
            let func = ident(it.next().expect("function name"));
            ExprKind::Call {
                func,
                args: it.map(expr).collect(),
            }
        }
        Rule::matrix => matrix_kind(p),
        r => unreachable!("grammar: unexpected primary {r:?}"),
    };
    Expr { kind, span: sp }
}

impl Expr {
    fn with_span(mut self, span: Span) -> Self {
        self.span = span;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_expr(s: &str) -> Expr {
        let src = format!("model M {{ x = {s}; }}");
        let f = parse(&src).unwrap();
        match &f.blocks[0].stmts[0].kind {
            StmtKind::Equation { rhs, .. } => rhs.clone(),
            _ => panic!(),
        }
    }

    fn show(e: &Expr) -> String {
        match &e.kind {
            ExprKind::Number { value, .. } => format!("{value}"),
            ExprKind::Imag(v) => format!("{v}i"),
            ExprKind::Name(p) => p.dotted(),
            ExprKind::Neg(a) => format!("(-{})", show(a)),
            ExprKind::Binary(op, a, b) => {
                let o = match op {
                    BinOp::Add => "+",
                    BinOp::Sub => "-",
                    BinOp::Mul => "*",
                    BinOp::Div => "/",
                    BinOp::Pow => "^",
                };
                format!("({} {o} {})", show(a), show(b))
            }
            ExprKind::Call { func, args } => {
                format!(
                    "{}({})",
                    func.name,
                    args.iter().map(show).collect::<Vec<_>>().join(", ")
                )
            }
            ExprKind::Matrix(_) => "[..]".into(),
        }
    }

    fn matrix_rows(s: &str) -> Vec<Vec<Expr>> {
        match parse_expr(s).kind {
            ExprKind::Matrix(rows) => rows,
            k => panic!("not a matrix: {k:?}"),
        }
    }

    /// The one-token reading of a matrix of plain numbers gives the same
    /// entries, spans included, as the general rule (forced here by a
    /// comment before the closing bracket, which the token does not take).
    #[test]
    fn numeric_matrix_token_equals_general_rule() {
        let body = "[ 1, -2.5e-3 ;+3,4.  ,\n .5E+2;-0, 7 ";
        let fast = matrix_rows(&format!("{body}]"));
        let general = matrix_rows(&format!("{body}/* general */]"));
        assert_eq!(fast, general);
        assert_eq!(fast.len(), 3);
        assert_eq!(fast.iter().map(Vec::len).collect::<Vec<_>>(), [2, 3, 2]);
        assert_eq!(show(&fast[0][1]), "(-0.0025)");
        // Entries that are not plain numbers take the general rule.
        for s in ["[1, 2i]", "[1, 2 [m]]", "[1, 2*x]", "[1, --2]", "[1, x]"] {
            let rows = matrix_rows(s);
            assert_eq!(rows[0].len(), 2, "{s}");
        }
    }

    #[test]
    fn precedence() {
        assert_eq!(
            show(&parse_expr("a + b * c ^ 2 ^ 3")),
            "(a + (b * (c ^ (2 ^ 3))))"
        );
        assert_eq!(
            show(&parse_expr("-x^2 - y / z / w")),
            "((-(x ^ 2)) - ((y / z) / w))"
        );
        assert_eq!(
            show(&parse_expr("g1.phi * sin(2*t)")),
            "(g1.phi * sin((2 * t)))"
        );
    }

    #[test]
    fn units_parse() {
        let e = parse_expr("2.5 [N*m*s/rad^2]");
        match e.kind {
            ExprKind::Number {
                value,
                unit: Some(u),
            } => {
                assert_eq!(value, 2.5);
                let f: Vec<(String, i32)> =
                    u.factors.iter().map(|(n, e, _)| (n.clone(), *e)).collect();
                assert_eq!(
                    f,
                    vec![
                        ("N".into(), 1),
                        ("m".into(), 1),
                        ("s".into(), 1),
                        ("rad".into(), -2)
                    ]
                );
            }
            _ => panic!(),
        }
    }

    #[test]
    fn a_missing_semicolon_is_named_where_the_statement_ends() {
        let e = parse("model M {\n    parameter k = 1\n    state x;\n}").unwrap_err();
        assert!(
            e.message.contains("expected `;`") && e.message.contains("line 2"),
            "{}",
            e.message
        );
        assert_eq!(e.span.end, "model M {\n    parameter k = 1".len());
        let e = parse("model M {\n    state x [m]\n    der(x) = -x;\n}").unwrap_err();
        assert!(e.message.contains("expected `;`"), "{}", e.message);
    }

    #[test]
    fn syntax_error_has_expectation() {
        let e = parse("model M { parameter k = ; }").unwrap_err();
        assert_eq!(e.code, Code::Syntax);
        assert!(e.message.contains("expression"), "{}", e.message);
    }

    #[test]
    fn unknown_keyword_statement() {
        let f = parse("model M { paramter k = 1; }").unwrap();
        assert!(matches!(
            f.blocks[0].stmts[0].kind,
            StmtKind::Unknown { .. }
        ));
    }
}
