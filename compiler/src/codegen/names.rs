//! Identifiers and comment text of generated code: every name the generator
//! writes comes through here, escaped for its target.
//!
//! The rules (documented in `docs/codegen.md`):
//!
//! - A name is first made an identifier: every character other than an
//!   ASCII letter, digit or `_` becomes `_`, runs of `_` become one (C++
//!   reserves every name with `__`), and a name that starts with a digit or
//!   is empty gets the prefix `in_` (fields) or `bank_` (banks).
//! - **C and C++** (the header is included from both): a field that is a
//!   keyword of C99/C11 or C++, a macro of the standard headers (`NULL`,
//!   `errno`, `assert`, ...), begins with `_` (reserved at file scope), or
//!   begins with the bank's own prefix (its macros and types) is changed:
//!   keywords and macros get a trailing `_` (`class` → `class_`), names
//!   starting with `_` or with the bank's prefix get the prefix `in_`
//!   (`_x` → `in_x`).
//! - **Rust:** a keyword is written as a raw identifier (`r#loop`); the
//!   five that cannot be raw (`_`, `crate`, `self`, `Self`, `super`) get a
//!   trailing `_` (`self` → `self_`).
//! - **A bank's module and file name** (`PaperFull` → `paper_full`) is the
//!   same for both targets; when it is a keyword of any of C, C++ or Rust
//!   it gets the suffix `_bank` (`Loop` → `loop_bank.rs`, `loop_bank_step`).
//! - Names made equal by these rules are told apart by `_2`, `_3`, ...
//! - Text in comments (names, units, the model's and operating point's
//!   names) keeps letters, digits and printable ASCII; any other character
//!   becomes `?`, and the sequences that would end or nest a comment (`*/`,
//!   `/*`, `//` in C; a line break anywhere) or form a C trigraph (`??`)
//!   are broken with a space.

/// Keywords of C99 and C11, of C++ (to C++23, including alternative tokens),
/// and macros of the C standard headers a translation unit including the
/// generated header may also include.
const C_RESERVED: &[&str] = &[
    // C99 / C11 / C23
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "_Alignas",
    "_Alignof",
    "_Atomic",
    "_Bool",
    "_Complex",
    "_Generic",
    "_Imaginary",
    "_Noreturn",
    "_Static_assert",
    "_Thread_local",
    "alignas",
    "alignof",
    "bool",
    "constexpr",
    "false",
    "nullptr",
    "static_assert",
    "thread_local",
    "true",
    "typeof",
    "typeof_unqual",
    // C++
    "and",
    "and_eq",
    "asm",
    "bitand",
    "bitor",
    "catch",
    "char8_t",
    "char16_t",
    "char32_t",
    "class",
    "compl",
    "concept",
    "consteval",
    "constinit",
    "const_cast",
    "co_await",
    "co_return",
    "co_yield",
    "decltype",
    "delete",
    "dynamic_cast",
    "explicit",
    "export",
    "friend",
    "mutable",
    "namespace",
    "new",
    "noexcept",
    "not",
    "not_eq",
    "operator",
    "or",
    "or_eq",
    "private",
    "protected",
    "public",
    "reflexpr",
    "reinterpret_cast",
    "requires",
    "static_cast",
    "template",
    "this",
    "throw",
    "try",
    "typeid",
    "typename",
    "using",
    "virtual",
    "wchar_t",
    "xor",
    "xor_eq",
    "final",
    "override",
    "import",
    "module",
    // Standard macros and objects that may be macros
    "NULL",
    "EOF",
    "errno",
    "assert",
    "stdin",
    "stdout",
    "stderr",
    "offsetof",
    "INFINITY",
    "NAN",
    "HUGE_VAL",
    "EDOM",
    "ERANGE",
    "EILSEQ",
    "CHAR_BIT",
    "INT_MAX",
    "INT_MIN",
    "UINT_MAX",
    "SIZE_MAX",
    "FLT_MAX",
    "DBL_MAX",
    "FLT_EPSILON",
    "DBL_EPSILON",
    "BUFSIZ",
    "FILENAME_MAX",
    "RAND_MAX",
    "EXIT_SUCCESS",
    "EXIT_FAILURE",
    "complex",
    "imaginary",
    "I",
    "va_arg",
    "va_start",
    "va_end",
    "va_copy",
    "setjmp",
    "unix",
    "linux",
];

/// Rust's strict and reserved keywords (2015 to 2024 editions).
const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "gen", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut",
    "pub", "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "try", "typeof", "unsized", "virtual", "yield", "_",
];

/// Rust keywords that cannot be raw identifiers.
const RUST_NOT_RAW: &[&str] = &["_", "crate", "self", "Self", "super"];

/// Which language an identifier is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lang {
    /// C, in a header that C++ includes too.
    C,
    Rust,
}

/// `name` as an identifier: ASCII letters, digits and single `_`s; a
/// leading digit or an empty result gets `lead`.
fn identifier(name: &str, lead: &str) -> String {
    let mut out = String::new();
    for c in name.chars() {
        let c = if c.is_ascii_alphanumeric() { c } else { '_' };
        if !(c == '_' && out.ends_with('_')) {
            out.push(c);
        }
    }
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out = format!("{lead}{out}");
    }
    out
}

fn is_reserved_anywhere(s: &str) -> bool {
    C_RESERVED.contains(&s) || RUST_KEYWORDS.contains(&s)
}

/// The module, file and function prefix of a bank (`PaperFull` →
/// `paper_full`), the same for C and Rust.
pub fn module_name(bank: &str) -> String {
    let out = super::snake(bank);
    let out = identifier(&out, "bank_");
    if is_reserved_anywhere(&out) || out.starts_with('_') {
        format!("{}_bank", out.trim_start_matches('_'))
    } else {
        out
    }
}

/// One field name per signal for `lang`, unique, in order (see the module
/// documentation). `prefix` is the bank's [`module_name`].
pub fn field_names(names: &[String], lang: Lang, prefix: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let lower = format!("{}_", prefix.to_ascii_lowercase());
    for n in names {
        let mut f = identifier(n, "in_");
        match lang {
            Lang::C => {
                if f.starts_with('_') || f.to_ascii_lowercase().starts_with(&lower) {
                    f = identifier(&format!("in_{f}"), "in_");
                }
                if C_RESERVED.contains(&f.as_str()) {
                    f.push('_');
                }
            }
            Lang::Rust => {
                if RUST_NOT_RAW.contains(&f.as_str()) {
                    f.push('_');
                } else if RUST_KEYWORDS.contains(&f.as_str()) {
                    f = format!("r#{f}");
                }
            }
        }
        push_unique(&mut out, f);
    }
    out
}

/// Upper-case macro suffixes (`f_w` → `F_W`), unique, in order; the caller
/// puts its own prefix before them.
pub fn macro_names(names: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        let base = identifier(n, "F_").to_ascii_uppercase();
        let base = base.trim_start_matches('_').to_string();
        push_unique(&mut out, if base.is_empty() { "F".into() } else { base });
    }
    out
}

/// `name` added to `out`, suffixed `_2`, `_3`, … until it is new there.
fn push_unique(out: &mut Vec<String>, name: String) {
    let mut f = name.clone();
    let mut k = 2;
    while out.contains(&f) {
        f = format!("{}_{k}", name.trim_end_matches('_'));
        k += 1;
    }
    out.push(f);
}

/// `text` safe inside a C block comment or a Rust line comment (see the
/// module documentation).
pub fn comment(text: &str) -> String {
    let mut s: String = text
        .chars()
        .map(|c| {
            if c.is_control() {
                ' '
            } else if c.is_ascii() || c.is_alphanumeric() {
                c
            } else {
                '?'
            }
        })
        .collect();
    for (from, to) in [("*/", "* /"), ("/*", "/ *"), ("//", "/ /"), ("??", "? ?")] {
        while s.contains(from) {
            s = s.replace(from, to);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn keywords_are_escaped_per_target() {
        let names = v(&[
            "class", "loop", "self", "_", "_x", "NULL", "y.x", "2a", "paper_N", "a__b",
        ]);
        assert_eq!(
            field_names(&names, Lang::C, "paper"),
            v(&[
                "class_",
                "loop",
                "self",
                "in_",
                "in_x",
                "NULL_",
                "y_x",
                "in_2a",
                "in_paper_N",
                "a_b"
            ])
        );
        assert_eq!(
            field_names(&names, Lang::Rust, "paper"),
            v(
                &[
                    "class", "r#loop", "self_", "__", "_x", "NULL", "y_x", "in_2a", "paper_N",
                    "a_b"
                ]
            )
        );
        assert_eq!(module_name("Loop"), "loop_bank");
        assert_eq!(module_name("Self"), "self_bank");
        assert_eq!(module_name("PaperFull"), "paper_full");
        assert_eq!(
            field_names(&v(&["a.b", "a_b"]), Lang::C, "p"),
            v(&["a_b", "a_b_2"])
        );
    }

    #[test]
    fn comments_cannot_be_closed_or_split() {
        let c = comment("x */ #error\n// y /* z ??/");
        assert!(!c.contains("*/") && !c.contains("/*") && !c.contains("//"));
        assert!(!c.contains('\n') && !c.contains("??"));
        assert!(!comment("***//").contains("*/"));
    }
}
