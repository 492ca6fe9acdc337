//! The identity bank of a fleet of k EMAs (3k sensor faults), stage by stage.
//! `cargo run --release --example fleet_fdi -- K [coupled]` (coupled: a
//! common load on every drivetrain, so the model does not split).
use fdic_compiler::fdi::genspec::fdichkspec;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use std::time::Instant;
fn main() {
    let ema = std::fs::read_to_string("models/ema.ema").unwrap();
    let k: usize = std::env::args()
        .nth(1)
        .and_then(|x| x.parse().ok())
        .unwrap_or(2);
    let coupled = std::env::args().nth(2).is_some_and(|a| a == "coupled");
    let fleet = if coupled {
        fdic::fleet::ema_fleet_coupled(&ema, k)
    } else {
        fdic::fleet::ema_fleet(&ema, k)
    };
    let t = Instant::now();
    let file = fdic_grammar::parse(&fleet).unwrap();
    let mut m = fdic_compiler::lower(&file, "Fleet").unwrap();
    let sys = fdic_compiler::linearize(&mut m, None).unwrap().system;
    let tl = t.elapsed();
    let mf = sys.groups.faults;
    let opts = FdiOptions::default();
    let rows: Vec<Vec<bool>> = (0..mf).map(|i| (0..mf).map(|j| i == j).collect()).collect();
    let t = Instant::now();
    let chk = fdichkspec(&sys, &rows, &opts).unwrap();
    let tc = t.elapsed();
    let t = Instant::now();
    let bank = efdisyn(&sys, &rows, &opts);
    let ts = t.elapsed();
    let t = Instant::now();
    let verified = bank
        .iter()
        .zip(&chk)
        .zip(&rows)
        .filter(|((f, c), row)| {
            f.as_ref().is_ok_and(|f| {
                verify(&sys, &f.q, row, c.least_order.unwrap_or(f.order), &opts).passed()
            })
        })
        .count();
    let tv = t.elapsed();
    let orders: Vec<i64> = bank
        .iter()
        .map(|f| f.as_ref().map_or(-1, |f| f.order as i64))
        .collect();
    println!(
        "k={k} ({} states, {mf} faults): parse+lower+linearize {tl:?}, feasibility {tc:?}, bank {ts:?}, verification {tv:?} ({verified}/{mf} verified); orders {orders:?}",
        sys.order()
    );
}
