//! Published FDI problems with the results the reference tools assert
//! (FaultDetectionTools.jl's tests), each model read from `models/examples`:
//! Yuan et al. (1997), the linearized Boeing 747 (Varga 2007), Xiong & Saif
//! (2000) Example 2. Signatures are compared as sets; least orders are
//! also certified by the independent oracle.

use fdic_compiler::fdi::genspec::{fdichkspec, fdigenspec};
use fdic_compiler::fdi::oracle;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::DescriptorSystem;

fn example(file: &str, model: &str) -> DescriptorSystem {
    let path = format!("{}/../models/examples/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let parsed = fdic_grammar::parse(&src).unwrap_or_else(|e| panic!("{path}: {e:?}"));
    let mut m = fdic_compiler::lower(&parsed, model).unwrap_or_else(|e| panic!("{path}: {e:?}"));
    fdic_compiler::linearize(&mut m, None)
        .unwrap_or_else(|e| panic!("{path}: {e:?}"))
        .system
}

fn rows(spec: &[&str]) -> Vec<Vec<bool>> {
    let mut v: Vec<Vec<bool>> = spec
        .iter()
        .map(|r| r.split_whitespace().map(|x| x == "1").collect())
        .collect();
    v.sort_by_key(|r| fdic_compiler::fdi::genspec::code(r));
    v
}

/// All nonzero rows over `mf` faults, in increasing binary order (Varga's `dec2binmat(1:2^mf−1)`).
fn all_rows(mf: usize) -> Vec<Vec<bool>> {
    (1..(1u32 << mf))
        .map(|i| (0..mf).map(|j| (i >> (mf - 1 - j)) & 1 == 1).collect())
        .collect()
}

fn opts(atol: f64, fd_tol: f64) -> FdiOptions {
    let mut o = FdiOptions {
        fd_tol,
        ..Default::default()
    };
    o.tol.atol_abcd = atol;
    o
}

#[test]
fn yuan_1997_eight_faults() {
    let sys = example("yuan1997.ema", "Yuan1997");
    let o = opts(1e-7, 1e-5);
    let weak = rows(&[
        "0 0 0 1 0 0 1 1",
        "0 1 1 0 1 1 1 0",
        "0 1 1 1 1 1 0 1",
        "0 1 1 1 1 1 1 1",
        "1 0 1 0 1 1 1 0",
        "1 0 1 1 1 1 0 1",
        "1 0 1 1 1 1 1 1",
        "1 1 0 0 1 1 0 0",
        "1 1 0 1 1 1 1 1",
        "1 1 1 0 0 1 1 0",
        "1 1 1 0 1 0 1 0",
        "1 1 1 0 1 1 1 0",
        "1 1 1 1 0 1 0 1",
        "1 1 1 1 0 1 1 1",
        "1 1 1 1 1 0 0 1",
        "1 1 1 1 1 0 1 1",
        "1 1 1 1 1 1 0 1",
        "1 1 1 1 1 1 1 1",
    ]);
    assert_eq!(fdigenspec(&sys, &o).unwrap(), weak);
    let strong_opts = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-3,
        ..o.clone()
    };
    let strong = rows(&[
        "0 0 0 1 0 0 1 1",
        "0 1 1 0 1 1 1 0",
        "0 1 1 1 1 1 0 1",
        "0 1 1 1 1 1 1 1",
        "1 0 1 0 1 1 1 0",
        "1 0 1 1 1 1 0 1",
        "1 0 1 1 1 1 1 1",
        "1 1 0 0 1 1 0 0",
        "1 1 0 1 1 1 1 1",
        "1 1 1 0 1 1 1 0",
        "1 1 1 1 1 1 0 1",
        "1 1 1 1 1 1 1 1",
    ]);
    assert_eq!(fdigenspec(&sys, &strong_opts).unwrap(), strong);
    // Every one of the 255 rows: feasible exactly for the achievable ones,
    // least orders at most the plant's order (asserted), certified by the oracle.
    let chk = fdichkspec(&sys, &all_rows(8), &o).unwrap();
    let feasible: Vec<Vec<bool>> = all_rows(8)
        .into_iter()
        .zip(&chk)
        .filter(|(_, c)| c.rdim() > 0)
        .map(|(r, _)| r)
        .collect();
    assert_eq!(feasible, weak);
    for (r, c) in all_rows(8).iter().zip(&chk) {
        if let Some(k) = c.least_order {
            assert!(k <= 4, "{r:?}: {k}");
            let or = oracle::least_order(&sys, r, &o, 6);
            assert_eq!(or.least_order, Some(k), "{r:?}: oracle {or:?}");
        }
    }
    // The strongly feasible rows of the weak set are the strong set.
    let chk = fdichkspec(&sys, &weak, &strong_opts).unwrap();
    let sfeas: Vec<Vec<bool>> = weak
        .iter()
        .zip(&chk)
        .filter(|(_, c)| c.rdim() > 0)
        .map(|(r, _)| r.clone())
        .collect();
    assert_eq!(sfeas, strong);
    // The weak bank verifies at its least orders.
    let bank = efdisyn(&sys, &weak, &o);
    for (i, f) in bank.iter().enumerate() {
        let f = f.as_ref().unwrap();
        let k = fdichkspec(&sys, &weak[i..=i], &o).unwrap()[0]
            .least_order
            .unwrap();
        assert_eq!(f.order, k);
        assert!(verify(&sys, &f.q, &weak[i], k, &o).passed());
    }
}

#[test]
fn boeing_747_five_actuator_faults() {
    let sys = example("boeing747.ema", "Boeing747");
    let o = opts(1e-7, 1e-5);
    let weak = rows(&[
        "0 0 0 0 1",
        "0 0 1 1 0",
        "0 0 1 1 1",
        "1 1 0 0 0",
        "1 1 0 0 1",
        "1 1 1 1 0",
        "1 1 1 1 1",
    ]);
    assert_eq!(fdigenspec(&sys, &o).unwrap(), weak);
    let so = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-5,
        ..opts(1e-8, 1e-5)
    };
    let strong = rows(&["1 1 1 1 1", "0 0 1 1 1", "1 1 0 0 1", "1 1 1 1 0"]);
    assert_eq!(fdigenspec(&sys, &so).unwrap(), strong);
    // fdichkspec over all 31 rows: rdims, basis orders and least orders of the feasible ones.
    let wo = opts(1e-8, 1e-5);
    let chk = fdichkspec(&sys, &all_rows(5), &wo).unwrap();
    let f: Vec<_> = chk.iter().filter(|c| c.rdim() > 0).collect();
    assert_eq!(
        f.iter().map(|c| c.rdim()).collect::<Vec<_>>(),
        [4, 4, 5, 4, 5, 5, 6]
    );
    assert_eq!(
        f.iter().map(|c| c.least_order.unwrap()).collect::<Vec<_>>(),
        [1, 2, 1, 2, 1, 1, 1]
    );
    let chk = fdichkspec(&sys, &all_rows(5), &so).unwrap();
    let f: Vec<_> = chk.iter().filter(|c| c.rdim() > 0).collect();
    assert_eq!(f.iter().map(|c| c.rdim()).collect::<Vec<_>>(), [5, 5, 5, 6]);
    assert_eq!(
        f.iter().map(|c| c.least_order.unwrap()).collect::<Vec<_>>(),
        [1, 1, 1, 1]
    );
}

#[test]
fn xiong_saif_2000_example_2() {
    let sys = example("xiong_saif2000_ex2.ema", "XiongSaif2000Ex2");
    let o = opts(1e-7, 1e-5);
    let want = rows(&["1 1", "0 1", "1 0"]);
    assert_eq!(fdigenspec(&sys, &o).unwrap(), want);
    let so = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-3,
        ..o.clone()
    };
    assert_eq!(fdigenspec(&sys, &so).unwrap(), want);
    let chk = fdichkspec(&sys, &all_rows(2), &o).unwrap();
    assert_eq!(chk.iter().map(|c| c.rdim()).collect::<Vec<_>>(), [1, 1, 2]);
    assert_eq!(
        chk.iter()
            .map(|c| c.basis_order().unwrap())
            .collect::<Vec<_>>(),
        [1, 1, 2]
    );
    assert_eq!(
        chk.iter()
            .map(|c| c.least_order.unwrap())
            .collect::<Vec<_>>(),
        [1, 1, 1]
    );
}
