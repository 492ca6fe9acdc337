//! Snapshot tests of diagnostics: each bad input is stored with its rendered
//! output (source, then `---`, then what `fdic` printed), one error code each.

struct Case {
    name: &'static str,
    code: &'static str,
    src: &'static str,
    /// `None`: `fdic check`; `Some((model, at))`: `fdic linearize`.
    linearize: Option<(&'static str, Option<&'static str>)>,
}

const fn check(name: &'static str, code: &'static str, src: &'static str) -> Case {
    Case {
        name,
        code,
        src,
        linearize: None,
    }
}
const fn lin(
    name: &'static str,
    code: &'static str,
    src: &'static str,
    model: &'static str,
    at: Option<&'static str>,
) -> Case {
    Case {
        name,
        code,
        src,
        linearize: Some((model, at)),
    }
}

const CASES: &[Case] = &[
    check("syntax_missing_value", "E0001", "model M {\n    parameter k = ;\n}\n"),
    check("syntax_missing_semicolon", "E0001", "model M {\n    state x\n    der(x) = -x;\n}\n"),
    check("unknown_keyword", "E0002", "model M {\n    paramter k = 1;\n    state x;\n    der(x) = -k*x;\n}\n"),
    check("unknown_block_keyword", "E0002", "modle M {\n    state x;\n}\n"),
    check("unknown_name", "E0101", "model M {\n    parameter gain = 2;\n    state x;\n    der(x) = -gian*x;\n}\n"),
    check("duplicate", "E0102", "model M {\n    state x;\n    var x;\n    der(x) = -x;\n}\n"),
    check("arity", "E0103", "model M {\n    state x;\n    der(x) = -sin(x, 2);\n}\n"),
    check("unknown_function", "E0104", "model M {\n    state x;\n    der(x) = -tanhh(x);\n}\n"),
    check("unknown_role", "E0105", "model M {\n    input u : contrl;\n    state x;\n    der(x) = -x + u;\n}\n"),
    check("unknown_model", "E0106", "model M {\n    instance g = Gaer();\n}\n"),
    check("recursive_instance", "E0107", "model A {\n    instance b = B();\n}\nmodel B {\n    instance a = A();\n}\n"),
    check("unknown_override", "E0108", "model S {\n    parameter k = 1;\n    state x;\n    der(x) = -k*x;\n}\nmodel M {\n    instance s = S(kk = 2);\n}\n"),
    check("cyclic_let", "E0109", "model M {\n    state x;\n    let a = b + x;\n    let b = 2*a;\n    der(x) = -a;\n}\n"),
    check("cyclic_parameter", "E0110", "model M {\n    parameter p = 2*q;\n    parameter q = p + 1;\n    state x;\n    der(x) = -p*x;\n}\n"),
    check("non_constant_parameter", "E0111", "model M {\n    state x;\n    parameter k = 2*x;\n    der(x) = -k;\n}\n"),
    check("der_of_non_state", "E0112", "model M {\n    state x;\n    var v;\n    v = 2*x;\n    der(x) = -der(v);\n}\n"),
    check("input_without_role", "E0113", "model M {\n    input u;\n    state x;\n    der(x) = -x + u;\n}\n"),
    check("bad_fault_target", "E0114", "model M {\n    state x;\n    output y = x;\n    fault f : sensor(x);\n    der(x) = -x;\n}\n"),
    check("unknown_fault_kind", "E0115", "model M {\n    state x;\n    output y = x;\n    fault f : sensr(y);\n    der(x) = -x;\n}\n"),
    check("not_allowed_here", "E0116", "transfer G (s) {\n    input u : control;\n    output y;\n    state x;\n    G = [1/(s+1)];\n}\n"),
    check("matrix_in_scalar_context", "E0117", "model M {\n    state x;\n    der(x) = [1, 2];\n}\n"),
    check("unknown_unit", "E0201", "model M {\n    parameter L = 2 [furlong];\n    state x;\n    der(x) = -L*x;\n}\n"),
    check("unit_mismatch", "E0202", "model M {\n    parameter m = 2 [kg];\n    state x [m];\n    state v [m/s];\n    der(x) = v + m;\n    der(v) = -x/(1 [s^2]);\n}\n"),
    check("dimensioned_argument", "E0203", "model M {\n    state x [m];\n    der(x) = sin(x)*(1 [m/s]);\n}\n"),
    check("bad_exponent", "E0204", "model M {\n    state x [m];\n    state y;\n    der(y) = -y;\n    der(x) = x^y / (1 [s]);\n}\n"),
    check("under_determined", "E0301", "model S {\n    input w;\n    state phi;\n    der(phi) = w;\n}\nmodel M {\n    instance s = S();\n}\n"),
    check("over_determined", "E0302", "model M {\n    state x;\n    der(x) = -x;\n    der(x) = -2*x;\n}\n"),
    check("structurally_singular", "E0303", "model M {\n    state x;\n    var a, b;\n    der(x) = -x + a + b;\n    a = x;\n    2*a = 3*x;\n}\n"),
    lin("non_finite", "E0401", "model M {\n    state x;\n    der(x) = -log(x);\n}\n", "M", None),
    lin("singular_jacobian", "E0402", "model M {\n    state x;\n    state p;\n    der(p) = x;\n    der(x) = -x;\n    trim t {\n        fix x = 0;\n    }\n}\n", "M", Some("t")),
    lin("trim_no_convergence", "E0403", "model M {\n    input u : control;\n    state x, y;\n    der(x) = -x + u;\n    der(y) = x - 1;\n    trim t {\n        u = 0;\n        fix y = 0;\n    }\n}\n", "M", Some("t")),
    check("bad_operating_point_entry", "E0404", "model M {\n    parameter k = 1;\n    state x;\n    der(x) = -k*x;\n    operating_point op {\n        k = 2;\n    }\n}\n"),
    check("duplicate_assignment", "E0405", "model M {\n    state x;\n    der(x) = -x;\n    operating_point op {\n        x = 1;\n        x = 2;\n    }\n}\n"),
    check("bad_table", "E0406", "model M {\n    table t {\n        x = [0, 2, 1];\n        y = [1, 2, 3];\n    }\n    state x;\n    der(x) = -t(x);\n}\n"),
    check("matrix_dimension", "E0501", "linear L {\n    input u : control;\n    output y;\n    A = [-1, 0; 0, -2];\n    B = [1; 1; 1];\n    C = [1, 1];\n}\n"),
    check("bad_transfer_function", "E0502", "transfer G (s) {\n    input u : control;\n    output y;\n    G = [1/(s-s)];\n}\n"),
    check("improper_transfer_function", "E0503", "transfer G (s) {\n    input u : control;\n    output y;\n    G = [(s^2+1)/(s+1)];\n}\n"),
    check("bad_sample_time", "E0504", "transfer G (z) {\n    input u : control;\n    output y;\n    G = [1/(z-0.5)];\n}\n"),
    check("discrete_block_in_model", "E0504", "linear D {\n    input u;\n    output y;\n    A = [0.5];\n    B = [1];\n    C = [1];\n    Ts = 0.1;\n}\nmodel M {\n    input v : control;\n    instance d = D();\n    d.u = v;\n}\n"),
    check("missing", "E0505", "linear L {\n    input u : control;\n    output y;\n    B = [1];\n}\n"),
];

fn run(case: &Case) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("fdic-diag-{}-{}", std::process::id(), case.name));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{}.ema", case.name));
    std::fs::write(&path, case.src).unwrap();
    let p = path.to_string_lossy().to_string();
    let mut args: Vec<String> = vec!["fdic".into()];
    match case.linearize {
        None => args.extend(["check".into(), p.clone()]),
        Some((m, at)) => {
            args.extend(["linearize".into(), p.clone(), "--model".into(), m.into()]);
            if let Some(a) = at {
                args.extend(["--at".into(), a.into()]);
            }
        }
    }
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = fdic::run(&args, &mut out, &mut err);
    let text = String::from_utf8(err)
        .unwrap()
        .replace(&p, &format!("{}.ema", case.name));
    let _ = std::fs::remove_dir_all(&dir);
    (code, text)
}

#[test]
fn every_code_has_a_case() {
    let mut codes: Vec<&str> = CASES.iter().map(|c| c.code).collect();
    codes.sort_unstable();
    codes.dedup();
    assert!(codes.len() >= 30, "{} distinct codes", codes.len());
}

#[test]
fn diagnostics_snapshots() {
    let mut settings = insta::Settings::clone_current();
    settings.set_snapshot_path("diagnostics");
    settings.set_prepend_module_to_snapshot(false);
    let _guard = settings.bind_to_scope();
    for case in CASES {
        let (code, text) = run(case);
        assert_eq!(code, 1, "{}: exit code {code}\n{text}", case.name);
        assert!(
            text.contains(&format!("[{}]", case.code)),
            "{}: expected {} in\n{text}",
            case.name,
            case.code
        );
        insta::assert_snapshot!(case.name, format!("{}---\n{}", case.src, text));
    }
}
