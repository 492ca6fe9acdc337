//! Inputs that used to crash or mislead: each must give a coded diagnostic
//! and a non-zero exit, never a panic.

mod common;
use common::run;

fn temp(name: &str, src: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("fdic-robust-{name}-{}.ema", std::process::id()));
    std::fs::write(&p, src).unwrap();
    p
}

/// A Jacobian entry that is infinite or NaN at the point (sqrt at 0, atan2
/// at the origin), or met by Newton's method on the way to a trim: error
/// E0401 on the equation, for every command that linearizes.
#[test]
fn non_differentiable_points_are_diagnosed() {
    let cases = [
        (
            "sqrt",
            "model A { state x, v; input u : control; input f : fault; output y1 = x; output y2 = v; der(x) = -sqrt(x) + u; der(v) = -v + f; }\nfdi S for A { }\n",
            "is not finite at operating point `zero`",
        ),
        (
            "atan2",
            "model A { state x, v; input u : control; output y = x; der(x) = -atan2(x, v) + u; der(v) = -v; }\n",
            "is not finite at operating point `zero`",
        ),
        (
            "trim",
            "model A { state x; output y = x; der(x) = sqrt(x) + 1; trim t { } }\n",
            "not differentiable at an iterate of `t`",
        ),
    ];
    for (name, src, needle) in cases {
        let p = temp(name, src);
        let path = p.to_str().unwrap();
        let mut cmds = vec![
            vec!["inspect", "--model", "A", path],
            vec!["linearize", "--model", "A", path],
        ];
        if src.contains("fdi ") {
            cmds.push(vec!["analyze", path]);
        }
        for cmd in cmds {
            let (code, _, err) = run(&cmd);
            assert_eq!(code, 1, "{name} {cmd:?}: {err}");
            assert!(
                err.contains("E0401") && err.contains(needle),
                "{name} {cmd:?}: {err}"
            );
        }
    }
}
