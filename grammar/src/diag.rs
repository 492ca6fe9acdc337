//! Diagnostics as plain data: a stable code, a byte span, a title, a label and
//! an optional hint. Rendering (line:column, caret) is a separate step done by
//! the command-line tool, so tests can assert on the data and on the rendering.

use serde::Serialize;

/// A byte range `[start, end)` into the source text.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    /// The smallest span covering both.
    pub fn join(self, other: Span) -> Span {
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
}

/// Stable diagnostic codes. The number never changes meaning; new codes are added
/// at the end of their range. `E00xx` syntax, `E01xx` names and declarations,
/// `E02xx` units, `E03xx` structure of the equations, `E04xx` numbers and
/// operating points, `E05xx` linear blocks and transfer functions, `E06xx` FDI specifications,
/// `E07xx` scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Code {
    /// Nesting or an expression deeper than the parser's documented limits.
    TooDeep,
    /// The text does not match the grammar.
    Syntax,
    /// A statement or block starts with a word that is not a keyword.
    UnknownKeyword,
    /// A name that is not declared in scope.
    UnknownName,
    /// A name declared twice in one scope.
    Duplicate,
    /// A function called with the wrong number of arguments.
    Arity,
    /// A function name that is not in the library.
    UnknownFunction,
    /// An input role that is not control, disturbance, fault, noise or aux.
    UnknownRole,
    /// An instance of a model that is not defined.
    UnknownModel,
    /// A model that instances itself, directly or through others.
    RecursiveInstance,
    /// An override of a parameter that the instanced model does not declare.
    UnknownOverride,
    /// `let` definitions that refer to each other in a cycle.
    CyclicLet,
    /// Parameters whose definitions refer to each other in a cycle.
    CyclicParameter,
    /// A parameter whose value depends on a signal (states, inputs, ...).
    NonConstantParameter,
    /// `der()` applied to something that is not a state.
    DerOfNonState,
    /// An input without a role used in the model being lowered.
    InputWithoutRole,
    /// A fault whose target is not an output (sensor) or input (actuator).
    BadFaultTarget,
    /// A fault kind other than `sensor` or `actuator`.
    UnknownFaultKind,
    /// A statement that this kind of block does not accept.
    NotAllowedHere,
    /// A matrix literal where a scalar is expected (or the reverse).
    MatrixInScalarContext,
    /// An imaginary number where a real value is expected.
    ImaginaryInRealContext,
    /// A unit name or prefix that is not known.
    UnknownUnit,
    /// Two sides of an equation (or of a sum) with different dimensions.
    UnitMismatch,
    /// A function argument that must be dimensionless but is not.
    DimensionedArgument,
    /// A non-constant exponent on a quantity that has a dimension.
    BadExponent,
    /// Fewer equations than unknowns.
    UnderDetermined,
    /// More equations than unknowns.
    OverDetermined,
    /// As many equations as unknowns, but no one-to-one assignment exists.
    StructurallySingular,
    /// A value that is not finite (division by zero, sqrt of a negative, ...).
    NonFinite,
    /// The Jacobian at an operating point is singular.
    SingularJacobian,
    /// Newton's method on the trim equations did not converge.
    TrimNoConvergence,
    /// An operating-point or trim statement naming something that cannot be set there.
    BadOperatingPointEntry,
    /// A name assigned twice in an operating point or trim.
    DuplicateAssignment,
    /// A lookup table that is malformed (lengths, order).
    BadTable,
    /// A matrix with the wrong dimensions for its block.
    MatrixDimension,
    /// A transfer function with a zero denominator, or not a rational function of s (or z).
    BadTransferFunction,
    /// An improper transfer function entry (more zeros than poles).
    ImproperTransferFunction,
    /// A sample time that is not positive, or given where it does not apply.
    BadSampleTime,
    /// A value is required but not given.
    Missing,
    /// A function argument outside the function's domain (`sat` with
    /// `lo > hi`, a negative `deadzone` width).
    BadArgument,
    /// A composition (`series`, `parallel`, `feedback`, `append`) whose
    /// arguments cannot be composed (count, port sizes, block kind).
    BadComposition,
    /// An FDI specification value that does not make sense (signature shape, pole, tolerance).
    BadSpecification,
    BadScenario,
    /// A model set or a tuning request that does not make sense.
    BadModelSet,
}

impl Code {
    /// The stable textual code, e.g. `E0101`.
    pub fn as_str(self) -> &'static str {
        use Code::*;
        match self {
            Syntax => "E0001",
            TooDeep => "E0003",
            UnknownKeyword => "E0002",
            UnknownName => "E0101",
            Duplicate => "E0102",
            Arity => "E0103",
            UnknownFunction => "E0104",
            UnknownRole => "E0105",
            UnknownModel => "E0106",
            RecursiveInstance => "E0107",
            UnknownOverride => "E0108",
            CyclicLet => "E0109",
            CyclicParameter => "E0110",
            NonConstantParameter => "E0111",
            DerOfNonState => "E0112",
            InputWithoutRole => "E0113",
            BadFaultTarget => "E0114",
            UnknownFaultKind => "E0115",
            NotAllowedHere => "E0116",
            MatrixInScalarContext => "E0117",
            ImaginaryInRealContext => "E0118",
            UnknownUnit => "E0201",
            UnitMismatch => "E0202",
            DimensionedArgument => "E0203",
            BadExponent => "E0204",
            UnderDetermined => "E0301",
            OverDetermined => "E0302",
            StructurallySingular => "E0303",
            NonFinite => "E0401",
            SingularJacobian => "E0402",
            TrimNoConvergence => "E0403",
            BadOperatingPointEntry => "E0404",
            DuplicateAssignment => "E0405",
            BadTable => "E0406",
            MatrixDimension => "E0501",
            BadTransferFunction => "E0502",
            ImproperTransferFunction => "E0503",
            BadSampleTime => "E0504",
            Missing => "E0505",
            BadComposition => "E0506",
            BadArgument => "E0507",
            BadSpecification => "E0601",
            BadScenario => "E0701",
            BadModelSet => "E0702",
        }
    }
}

impl Serialize for Diagnostic {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Diagnostic", 7)?;
        st.serialize_field("code", self.code.as_str())?;
        st.serialize_field("severity", &self.severity)?;
        st.serialize_field("message", &self.message)?;
        st.serialize_field("span", &self.span)?;
        st.serialize_field("label", &self.label)?;
        st.serialize_field("hint", &self.hint)?;
        st.serialize_field("related", &self.related)?;
        st.end()
    }
}

/// One diagnostic: what went wrong, where, and how to fix it.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub code: Code,
    pub severity: Severity,
    /// The title: one line, lower case, no trailing period.
    pub message: String,
    pub span: Span,
    /// Text shown at the caret.
    pub label: String,
    pub hint: Option<String>,
    /// Secondary locations (e.g. the first definition of a duplicate).
    pub related: Vec<(Span, String)>,
}

impl Diagnostic {
    pub fn error(code: Code, span: Span, message: impl Into<String>) -> Self {
        let message = message.into();
        Diagnostic {
            code,
            severity: Severity::Error,
            label: String::new(),
            message,
            span,
            hint: None,
            related: Vec::new(),
        }
    }
    pub fn warning(code: Code, span: Span, message: impl Into<String>) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, span, message)
        }
    }
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }
    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }
    pub fn related(mut self, span: Span, text: impl Into<String>) -> Self {
        self.related.push((span, text.into()));
        self
    }
    /// Hint "did you mean `c`?" with the closest candidate to `word` (see
    /// [`did_you_mean`]), or the `otherwise` hint when none is close.
    pub fn suggest<'a, I>(self, word: &str, candidates: I, otherwise: Option<String>) -> Self
    where
        I: IntoIterator<Item = &'a str>,
    {
        match (did_you_mean(word, candidates), otherwise) {
            (Some(c), _) => self.hint(format!("did you mean `{c}`?")),
            (None, Some(h)) => self.hint(h),
            (None, None) => self,
        }
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// Levenshtein distance, for "did you mean" suggestions.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let sub = prev[j - 1] + usize::from(a[i - 1] != b[j - 1]);
            cur[j] = sub.min(prev[j] + 1).min(cur[j - 1] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The closest candidate within a distance that scales with the word length,
/// or `None`. Ties are broken by candidate order, so the answer is deterministic.
pub fn did_you_mean<'a, I>(word: &str, candidates: I) -> Option<String>
where
    I: IntoIterator<Item = &'a str>,
{
    let n = word.chars().count();
    // Long words have no near neighbour among names (and the edit distance
    // is quadratic in the lengths).
    if n > 64 {
        return None;
    }
    let limit = (n / 3).max(1);
    let w = word.to_lowercase();
    // Ties go to a candidate that contains the word's letters in order
    // (`sgn`: `sign` before `sin`).
    let subsequence = |c: &str| {
        let mut it = c.chars();
        w.chars().all(|x| it.any(|y| y == x))
    };
    let mut best: Option<(usize, bool, &str)> = None;
    for c in candidates {
        let m = c.chars().count();
        if m.abs_diff(n) > limit {
            continue;
        }
        let lc = c.to_lowercase();
        let d = edit_distance(&w, &lc);
        let sub = subsequence(&lc);
        let better = match best {
            None => true,
            Some((bd, bs, _)) => d < bd || (d == bd && sub && !bs),
        };
        if d <= limit && better {
            best = Some((d, sub, c));
        }
    }
    best.map(|(_, _, c)| c.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(
            did_you_mean("paramter", ["parameter", "state"]).as_deref(),
            Some("parameter")
        );
        assert_eq!(did_you_mean("xyz", ["parameter", "state"]), None);
        assert_eq!(
            did_you_mean("sgn", ["sin", "sign"]).as_deref(),
            Some("sign")
        );
        assert_eq!(did_you_mean(&"x".repeat(100_000), ["x"]), None);
    }
}
