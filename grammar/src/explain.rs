//! The error-code catalogue of `fdic explain CODE`: for every [`Code`], what
//! it means, a small input that produces it, the command that reports it,
//! and how to fix it. `tests/explain.rs` runs every example and checks that
//! it reports its code.

use crate::Code;

/// Which command reports a code for its example.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reported {
    /// `fdic check FILE`.
    Check,
    /// `fdic linearize FILE --model M [--at P]`.
    Linearize(&'static str, Option<&'static str>),
    /// `fdic analyze FILE --spec S`.
    Analyze(&'static str),
}

/// One entry of the catalogue.
#[derive(Clone, Debug)]
pub struct Explanation {
    pub code: Code,
    /// One line.
    pub title: &'static str,
    /// What it means and why `fdic` refuses it.
    pub meaning: &'static str,
    /// A small `.ema` input that produces it.
    pub example: String,
    pub reported: Reported,
    /// How to fix it.
    pub fix: &'static str,
}

impl Code {
    /// Every code, in the order of their numbers (a new variant must be
    /// added here; [`explain`]'s exhaustive match asks for its entry).
    pub const ALL: [Code; 44] = [
        Code::Syntax,
        Code::UnknownKeyword,
        Code::TooDeep,
        Code::UnknownName,
        Code::Duplicate,
        Code::Arity,
        Code::UnknownFunction,
        Code::UnknownRole,
        Code::UnknownModel,
        Code::RecursiveInstance,
        Code::UnknownOverride,
        Code::CyclicLet,
        Code::CyclicParameter,
        Code::NonConstantParameter,
        Code::DerOfNonState,
        Code::InputWithoutRole,
        Code::BadFaultTarget,
        Code::UnknownFaultKind,
        Code::NotAllowedHere,
        Code::MatrixInScalarContext,
        Code::ImaginaryInRealContext,
        Code::UnknownUnit,
        Code::UnitMismatch,
        Code::DimensionedArgument,
        Code::BadExponent,
        Code::UnderDetermined,
        Code::OverDetermined,
        Code::StructurallySingular,
        Code::NonFinite,
        Code::SingularJacobian,
        Code::TrimNoConvergence,
        Code::BadOperatingPointEntry,
        Code::DuplicateAssignment,
        Code::BadTable,
        Code::MatrixDimension,
        Code::BadTransferFunction,
        Code::ImproperTransferFunction,
        Code::BadSampleTime,
        Code::Missing,
        Code::BadComposition,
        Code::BadArgument,
        Code::BadSpecification,
        Code::BadScenario,
        Code::BadModelSet,
    ];

    /// The code written `E0301` (case-insensitive, with or without the `E`).
    pub fn parse(text: &str) -> Option<Code> {
        let t = text.trim().to_ascii_uppercase();
        let t = if t.starts_with('E') {
            t
        } else {
            format!("E{t}")
        };
        Code::ALL.iter().copied().find(|c| c.as_str() == t)
    }
}

/// The catalogue entry of `code`.
pub fn explain(code: Code) -> Explanation {
    use Code::*;
    use Reported::*;
    let e = |title, meaning, example: &str, reported, fix| Explanation {
        code,
        title,
        meaning,
        example: example.to_string(),
        reported,
        fix,
    };
    match code {
        Syntax => e(
            "the text does not match the grammar",
            "The parser expected something else at this place: a missing `;`, a missing value, an unbalanced bracket. The message says what was expected.",
            "model M {\n    parameter k = ;\n}\n",
            Check,
            "Write what the message expects at the caret (here a value after `=`).",
        ),
        UnknownKeyword => e(
            "a statement or block starts with a word that is not a keyword",
            "Blocks start with `model`, `linear`, `transfer` or `fdi`; statements with `parameter`, `state`, `var`, `input`, `output`, `fault`, `let`, `instance`, `table`, `operating_point`, `trim`, or an equation. A misspelt keyword is reported with the closest one.",
            "model M {\n    paramter k = 1;\n    state x;\n    der(x) = -k*x;\n}\n",
            Check,
            "Use the keyword the hint suggests.",
        ),
        TooDeep => e(
            "nesting or definitions deeper than the documented limits",
            "Brackets nest at most 256 deep, expressions 1000 levels, `let`s and parameters may refer to each other 1000 deep, instances nest 1000 deep and flatten to at most 10,000 block instances. Deeper input is refused rather than risking the stack.",
            &format!(
                "model M {{\n    state x;\n    der(x) = -{}x{};\n}}\n",
                "(".repeat(300),
                ")".repeat(300)
            ),
            Check,
            "Split the expression with `let` definitions, or flatten the hierarchy.",
        ),
        UnknownName => e(
            "a name that is not declared in scope",
            "Every signal, parameter and `let` must be declared in the block that uses it (or reached as `instance.signal`).",
            "model M {\n    parameter gain = 2;\n    state x;\n    der(x) = -gian*x;\n}\n",
            Check,
            "Declare the name, or use the declared name the hint suggests.",
        ),
        Duplicate => e(
            "a name declared twice in one scope",
            "Names are unique per block: a state, a variable, a parameter and a `let` cannot share one; an FDI specification name is unique per file.",
            "model M {\n    state x;\n    var x;\n    der(x) = -x;\n}\n",
            Check,
            "Rename one of the two; the related location shows the first.",
        ),
        Arity => e(
            "a function called with the wrong number of arguments",
            "Library functions have fixed arities (`sin(x)`, `atan2(y, x)`, `sat(x, lo, hi)`, ...).",
            "model M {\n    state x;\n    der(x) = -sin(x, 2);\n}\n",
            Check,
            "Call the function with the arguments the message lists.",
        ),
        UnknownFunction => e(
            "a function name that is not in the library",
            "Only the library's functions can be called (the hint lists the closest; a table is called by its name).",
            "model M {\n    state x;\n    der(x) = -tanhh(x);\n}\n",
            Check,
            "Use a library function or declare a `table`.",
        ),
        UnknownRole => e(
            "an input role that is not control, disturbance, fault, noise or aux",
            "An input's role says how the FDI synthesis treats it: known (`control`), decoupled (`disturbance`), to be detected (`fault`), attenuated (`noise`), or `aux`.",
            "model M {\n    input u : contrl;\n    state x;\n    der(x) = -x + u;\n}\n",
            Check,
            "Write one of the five roles.",
        ),
        UnknownModel => e(
            "an instance of a model that is not defined",
            "`instance g = Name(...)` needs a block `Name` in the file.",
            "model M {\n    instance g = Gaer();\n}\n",
            Check,
            "Define the block or correct its name.",
        ),
        RecursiveInstance => e(
            "a model that instances itself, directly or through others",
            "Instances form a tree: a block cannot contain itself.",
            "model A {\n    instance b = B();\n}\nmodel B {\n    instance a = A();\n}\n",
            Check,
            "Break the cycle.",
        ),
        UnknownOverride => e(
            "an override of a parameter that the instanced model does not declare",
            "`instance s = S(k = 2)` may override only parameters `S` declares.",
            "model S {\n    parameter k = 1;\n    state x;\n    der(x) = -k*x;\n}\nmodel M {\n    instance s = S(kk = 2);\n}\n",
            Check,
            "Override a declared parameter (the hint names the closest).",
        ),
        CyclicLet => e(
            "`let` definitions that refer to each other in a cycle",
            "A `let` is a name for an expression; a cycle has no value. Algebraic loops are written with `var` and an equation.",
            "model M {\n    state x;\n    let a = b + x;\n    let b = 2*a;\n    der(x) = -a;\n}\n",
            Check,
            "Declare one of them as a `var` with its equation.",
        ),
        CyclicParameter => e(
            "parameters whose definitions refer to each other in a cycle",
            "Parameters are constants evaluated before everything else; a cycle has no value.",
            "model M {\n    parameter p = 2*q;\n    parameter q = p + 1;\n    state x;\n    der(x) = -p*x;\n}\n",
            Check,
            "Give one of them a value that does not depend on the other.",
        ),
        NonConstantParameter => e(
            "a parameter whose value depends on a signal",
            "Parameters are constants; an expression of states or inputs is a `let`.",
            "model M {\n    state x;\n    parameter k = 2*x;\n    der(x) = -k;\n}\n",
            Check,
            "Write it as `let`.",
        ),
        DerOfNonState => e(
            "`der()` applied to something that is not a state",
            "Only declared states have derivatives; a variable's derivative would raise the index of the model.",
            "model M {\n    state x;\n    var v;\n    v = 2*x;\n    der(x) = -der(v);\n}\n",
            Check,
            "Declare the signal as a `state`, or differentiate its definition by hand.",
        ),
        InputWithoutRole => e(
            "an input without a role in the model being lowered",
            "A top-level model's inputs need a role for the FDI analysis; an input without one must be connected when the model is instanced.",
            "model M {\n    input u;\n    state x;\n    der(x) = -x + u;\n}\n",
            Check,
            "Give the input a role (`input u : control;`) or connect it from an enclosing model.",
        ),
        BadFaultTarget => e(
            "a fault whose target is not an output (sensor) or an input (actuator)",
            "`fault f : sensor(y)` adds f to output y; `fault f : actuator(u)` adds it to input u.",
            "model M {\n    state x;\n    output y = x;\n    fault f : sensor(x);\n    der(x) = -x;\n}\n",
            Check,
            "Name an output for a sensor fault, an input for an actuator fault.",
        ),
        UnknownFaultKind => e(
            "a fault kind other than `sensor` or `actuator`",
            "Faults are additive on a sensor (output) or an actuator (input).",
            "model M {\n    state x;\n    output y = x;\n    fault f : sensr(y);\n    der(x) = -x;\n}\n",
            Check,
            "Write `sensor(...)` or `actuator(...)`.",
        ),
        NotAllowedHere => e(
            "a statement this kind of block does not accept",
            "`linear` blocks take matrices, `transfer` blocks a transfer matrix, `model` blocks equations; states belong to models.",
            "transfer G (s) {\n    input u : control;\n    output y;\n    state x;\n    G = [1/(s+1)];\n}\n",
            Check,
            "Move the statement to a block that accepts it.",
        ),
        MatrixInScalarContext => e(
            "a matrix literal where a scalar is expected (or the reverse)",
            "Equations of a `model` are scalar; matrices belong to `linear` and `transfer` blocks.",
            "model M {\n    state x;\n    der(x) = [1, 2];\n}\n",
            Check,
            "Write one equation per component, or use a `linear` block.",
        ),
        ImaginaryInRealContext => e(
            "an imaginary number where a real value is expected",
            "Signals and parameters are real; complex numbers appear only as poles of an FDI specification.",
            "model M {\n    state x;\n    der(x) = -x + 2i;\n}\n",
            Check,
            "Remove the imaginary part; complex poles go in `poles -2+3i, -2-3i;`.",
        ),
        UnknownUnit => e(
            "a unit name or prefix that is not known",
            "Units are SI base and derived units with SI prefixes, and a few common others (`rpm`, `deg`, `Hz`, ...).",
            "model M {\n    parameter L = 2 [furlong];\n    state x;\n    der(x) = -L*x;\n}\n",
            Check,
            "Use a known unit (the hint suggests the closest); the micro prefix is `u` or `µ`.",
        ),
        UnitMismatch => e(
            "two sides of an equation, or two terms of a sum, with different dimensions",
            "Every equation and sum is checked dimensionally; a mismatch is usually a missing factor or a wrong unit.",
            "model M {\n    parameter m = 2 [kg];\n    state x [m];\n    state v [m/s];\n    der(x) = v + m;\n    der(v) = -x/(1 [s^2]);\n}\n",
            Check,
            "Fix the term whose dimension the message names.",
        ),
        DimensionedArgument => e(
            "a function argument that must be dimensionless but is not",
            "`sin`, `exp`, `log` and the like take dimensionless arguments.",
            "model M {\n    state x [m];\n    der(x) = sin(x)*(1 [m/s]);\n}\n",
            Check,
            "Divide the argument by a reference quantity.",
        ),
        BadExponent => e(
            "a non-constant exponent on a quantity with a dimension",
            "`x^y` with a dimensioned `x` needs a constant `y` (the dimension of the result must be known).",
            "model M {\n    state x [m];\n    state y;\n    der(y) = -y;\n    der(x) = x^y / (1 [s]);\n}\n",
            Check,
            "Make the base dimensionless or the exponent a constant.",
        ),
        UnderDetermined => e(
            "fewer equations than unknowns",
            "Each state needs its `der()` equation and each `var` an equation; an input left unconnected inside an instance is an unknown too.",
            "model S {\n    input w;\n    state phi;\n    der(phi) = w;\n}\nmodel M {\n    instance s = S();\n}\n",
            Check,
            "Add the missing equation or connect the input (`s.w = ...;`).",
        ),
        OverDetermined => e(
            "more equations than unknowns",
            "Two equations define the same unknown.",
            "model M {\n    state x;\n    der(x) = -x;\n    der(x) = -2*x;\n}\n",
            Check,
            "Remove the extra equation.",
        ),
        StructurallySingular => e(
            "as many equations as unknowns, but no one-to-one assignment exists",
            "Some equations constrain the same unknowns while others are left free (the model's structure is singular, whatever the values).",
            "model M {\n    state x;\n    var a, b;\n    der(x) = -x + a + b;\n    a = x;\n    2*a = 3*x;\n}\n",
            Check,
            "Give every unknown its own equation (the message lists the unmatched ones).",
        ),
        NonFinite => e(
            "a value that is not finite",
            "A division by zero, the logarithm of zero, the square root of a negative number, or an infinite derivative at the operating point.",
            "model M {\n    state x;\n    der(x) = -log(x);\n}\n",
            Linearize("M", None),
            "Choose an operating point inside the functions' domains, or fix the parameter.",
        ),
        SingularJacobian => e(
            "the Jacobian at an operating point is singular",
            "A trim cannot be solved when its equations do not determine its free variables.",
            "model M {\n    state x;\n    state p;\n    der(p) = x;\n    der(x) = -x;\n    trim t {\n        fix x = 0;\n    }\n}\n",
            Linearize("M", Some("t")),
            "Fix the variables the equations do not determine (the message names them).",
        ),
        TrimNoConvergence => e(
            "Newton's method on the trim equations did not converge",
            "The trim equations have no solution near the start, or none at all. In a `trim`, `u = v;` holds an input at v, `fix x = v;` holds a state at v, `x = v;` on a state or algebraic variable is only the start guess of Newton's method (the trim moves it), and `free u = v;` lets an input move, starting from v; everything else starts from 0.",
            "model M {\n    input u : control;\n    state x, y;\n    der(x) = -x + u;\n    der(y) = x - 1;\n    trim t {\n        u = 0;\n        fix y = 0;\n    }\n}\n",
            Linearize("M", Some("t")),
            "Free another input (`free u;`), or give a start guess closer to the solution (`x = 0.5 [m];` inside the `trim`; `fix x = 0.5 [m];` to hold it there).",
        ),
        BadOperatingPointEntry => e(
            "an operating-point or trim statement naming something that cannot be set there",
            "Operating points set states, variables and inputs; parameters are set where they are declared or overridden.",
            "model M {\n    parameter k = 1;\n    state x;\n    der(x) = -k*x;\n    operating_point op {\n        k = 2;\n    }\n}\n",
            Check,
            "Set a signal, or override the parameter in an instance.",
        ),
        DuplicateAssignment => e(
            "a name assigned twice in an operating point or trim",
            "Each signal has one value at an operating point.",
            "model M {\n    state x;\n    der(x) = -x;\n    operating_point op {\n        x = 1;\n        x = 2;\n    }\n}\n",
            Check,
            "Keep one assignment.",
        ),
        BadTable => e(
            "a lookup table that is malformed",
            "Tables need at least two points, breakpoints strictly increasing, and as many values as breakpoints.",
            "model M {\n    table t {\n        x = [0, 2, 1];\n        y = [1, 2, 3];\n    }\n    state x;\n    der(x) = -t(x);\n}\n",
            Check,
            "Sort the breakpoints and match the lengths.",
        ),
        MatrixDimension => e(
            "a matrix with the wrong dimensions for its block",
            "In a `linear` block, A is n x n, B n x inputs, C outputs x n, D outputs x inputs.",
            "linear L {\n    input u : control;\n    output y;\n    A = [-1, 0; 0, -2];\n    B = [1; 1; 1];\n    C = [1, 1];\n}\n",
            Check,
            "Give the matrix the dimensions the message states.",
        ),
        BadTransferFunction => e(
            "a transfer function that is not a usable rational function",
            "A zero denominator, a non-rational expression in s (or z), or a realization that does not reproduce the entry at test frequencies.",
            "transfer G (s) {\n    input u : control;\n    output y;\n    G = [1/(s-s)];\n}\n",
            Check,
            "Write a proper rational function with a nonzero denominator.",
        ),
        ImproperTransferFunction => e(
            "an improper transfer function entry",
            "An entry with more zeros than poles has no state-space realization with E = I, and its derivative action amplifies noise.",
            "transfer G (s) {\n    input u : control;\n    output y;\n    G = [(s^2+1)/(s+1)];\n}\n",
            Check,
            "Add poles (a roll-off) so the entry is proper.",
        ),
        BadSampleTime => e(
            "a sample time that is missing, not positive, or given where it does not apply",
            "Discrete blocks (`z`, or `Ts = ...`) need a positive sample time; a discrete block cannot be part of a continuous model.",
            "transfer G (z) {\n    input u : control;\n    output y;\n    G = [1/(z-0.5)];\n}\n",
            Check,
            "Give `Ts = 0.01` (seconds) to the discrete block, or keep discrete blocks on their own.",
        ),
        Missing => e(
            "a value is required but not given",
            "A block lacks a required part, for example the A matrix of a `linear` block.",
            "linear L {\n    input u : control;\n    output y;\n    B = [1];\n}\n",
            Check,
            "Add the missing statement the message names.",
        ),
        BadComposition => e(
            "a composition whose arguments cannot be composed",
            "`series(G, H)`, `parallel(G, H)`, `feedback(G, H[, +1])` and `append(...)` need linear or transfer blocks with matching port sizes and the right number of arguments.",
            "transfer G (s) {\n    input u : control;\n    output y;\n    G = [1/(s+1)];\n}\nmodel M {\n    instance g = series(G);\n}\n",
            Check,
            "Pass the arguments the operator takes (the message says which).",
        ),
        BadArgument => e(
            "a function argument outside the function's domain",
            "`sat(x, lo, hi)` needs lo <= hi; `deadzone(x, w)` a nonnegative width.",
            "model M {\n    state x;\n    der(x) = -sat(x, 1, -1);\n}\n",
            Check,
            "Swap the limits or correct the width.",
        ),
        BadSpecification => e(
            "an FDI specification value that does not make sense",
            "A signature of the wrong shape, a pole outside the stability region, a tolerance or reduction tolerance out of range, a discretization without a sample time, a threshold that is not positive.",
            "model M {\n    input u : control;\n    input f : fault;\n    state x;\n    output y = x;\n    der(x) = -x + u + f;\n}\nfdi S for M \"s\" {\n    reduce balanced tol -1;\n}\n",
            Check,
            "Give the value in the range the message states.",
        ),
        BadScenario => e(
            "a scenario value that does not make sense",
            "A scenario without a duration, a negative duration or step, an unknown integrator or integrator option, a stuck or gain injection on a fault that is not a sensor fault, a seed that is not an integer, too many steps for the duration.",
            "model M {\n    input u : control;\n    state x;\n    output y = x;\n    der(x) = -x + u;\n}\nscenario S for M {\n    duration -1 [s];\n}\n",
            Check,
            "Give the value in the range the message states.",
        ),
        BadModelSet => e(
            "a model set or tuning request that does not make sense",
            "A model set with `samples` or `grid` but no `uncertain` range, a sample or grid count that is not a positive whole number, a grid of more than 10000 models, a variant that sets something other than a parameter, a `tune` statement naming a model set of another model or an unknown option, a weight that is not positive.",
            "model M {\n    parameter a = 1;\n    input u : control;\n    state x;\n    output y = x;\n    der(x) = -a*x + u;\n}\nmodelset S for M {\n    samples 0;\n}\n",
            Check,
            "Give the value in the range the message states; `fdic explain E0702` lists the statements of a model set.",
        ),
    }
}
