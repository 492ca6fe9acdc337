use faer::Mat;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::{DescriptorSystem, InputGroups};
use serde_json::Value;
fn mat(v: &Value, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| v[i][j].as_f64().unwrap())
}
#[test]
fn dbg() {
    let want = std::env::var("CASE").unwrap();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/least_order_reference.json"
    );
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for c in data["cases"].as_array().unwrap() {
        if c["name"] != want.as_str() {
            continue;
        }
        let dim = |k: &str| c[k].as_u64().unwrap() as usize;
        let (n, m, p) = (dim("n"), dim("m"), dim("p"));
        let mut s = DescriptorSystem::standard(
            mat(&c["A"], n, n),
            mat(&c["B"], n, m),
            mat(&c["C"], p, n),
            mat(&c["D"], p, m),
        );
        if !c["E"].is_null() {
            s.e = Some(mat(&c["E"], n, n));
        }
        s.groups = InputGroups {
            controls: dim("mu"),
            disturbances: dim("md"),
            faults: dim("mf"),
            ..Default::default()
        };
        let opts = FdiOptions::default();
        println!(
            "features {} poles {:?}",
            c["features"],
            fdic_compiler::numerics::pencil::system_poles(&s, &opts.tol).finite_eigenvalues
        );
        for r in c["rows"].as_array().unwrap() {
            let row: Vec<bool> = r["row"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64() == Some(1))
                .collect();
            let (pb, an) = fdic_compiler::fdi::synthesis::analyze_row(
                &s,
                &row,
                &opts,
                fdic_compiler::fdi::least_order::Until::AllIndices,
            )
            .unwrap();
            println!(
                "row {row:?} want q {} deg {} lo {}: got q {} range {:?} dims {:?} least {:?}",
                r["q"], r["degrees"], r["least_order"], pb.q, pb.range, an.dims, an.least_order
            );
            println!(
                "  sample pts {:?}",
                &pb.samples.points[..6.min(pb.samples.points.len())]
            );
            for (x, v) in pb.samples.points.iter().zip(&pb.samples.values).take(4) {
                println!(
                    "   G({x:.3}) sv {:?}",
                    fdic_compiler::numerics::linalg::singular_values(v.as_ref())
                );
            }
        }
    }
}
