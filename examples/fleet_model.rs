//! Write the fleet of k EMAs as a model file with an identity-bank
//! specification `FleetBank`, for the CLI:
//! `cargo run --release --example fleet_model -- 20 > fleet.ema`
fn main() {
    let ema = std::fs::read_to_string("models/ema.ema").unwrap();
    let k: usize = std::env::args()
        .nth(1)
        .and_then(|x| x.parse().ok())
        .unwrap_or(20);
    print!("{}", fdic::fleet::ema_fleet(&ema, k));
    println!(
        "\nfdi FleetBank for Fleet \"identity bank of the fleet\" {{\n    signature identity;\n}}"
    );
}
