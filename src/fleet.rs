//! Generated models for benchmarks and scale tests: a fleet of `k` EMAs
//! (the drivetrain of `models/ema.ema`, instanced `k` times) monitored together.

/// The text of `models/ema.ema` plus a model `Fleet` with `k` drivetrains,
/// each with its own voltage (control), load (disturbance), four sensors and
/// three sensor faults: 9k dynamic states.
pub fn ema_fleet(ema_source: &str, k: usize) -> String {
    fleet(ema_source, k, false)
}

/// The same fleet with one more disturbance `M0` (a common base load) acting
/// on every drivetrain: the model no longer splits into decoupled parts, so
/// the bank takes the dense path.
pub fn ema_fleet_coupled(ema_source: &str, k: usize) -> String {
    fleet(ema_source, k, true)
}

fn fleet(ema_source: &str, k: usize, coupled: bool) -> String {
    let mut s = String::from(ema_source);
    s.push_str("\nmodel Fleet \"generated: a fleet of EMAs\" {\n");
    if coupled {
        s.push_str("    input M0 [N*m] : disturbance;\n");
    }
    let common = if coupled { " + M0" } else { "" };
    for i in 1..=k {
        s.push_str(&format!(
            "    input U{i} [V] : control;\n    input M{i} [N*m] : disturbance;\n    instance dt{i} = Drivetrain();\n    \
             dt{i}.U = U{i};\n    dt{i}.F_act = -dt{i}.n3*(M{i}{common});\n    \
             output y_phi{i} [rad] = dt{i}.phi_M;\n    output y_w{i} [rad/s] = dt{i}.w_M;\n    \
             output y_I{i} [A] = dt{i}.I_M;\n    output y_x{i} [m] = dt{i}.x_A;\n    \
             fault f_w{i} [rad/s] : sensor(y_w{i});\n    fault f_I{i} [A] : sensor(y_I{i});\n    fault f_x{i} [m] : sensor(y_x{i});\n"
        ));
    }
    s.push_str("}\n");
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn fleet_of_twenty_has_180_dynamic_states() {
        let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema"))
            .unwrap();
        let text = super::ema_fleet(&src, 20);
        let file = fdic_grammar::parse(&text).unwrap();
        let mut m = fdic_compiler::lower(&file, "Fleet").unwrap();
        let l = fdic_compiler::linearize(&mut m, None).unwrap();
        assert_eq!(l.rank_e, 180);
        assert_eq!(l.system.groups.faults, 60);
    }
}
