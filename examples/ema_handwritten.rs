//! The EMA benchmark of `models/ema.ema` (`EmaBenchmark`, scenario
//! `Manoeuvre`) with a hand-written right-hand side, integrated by the same
//! fixed-step RK4 of `fdic_runtime::integrate` with the same bank in the
//! loop: the peer of `fdic simulate` in `scripts/bench_simulate.py`.
//!
//! `cargo run --release --example ema_handwritten [DURATION]` prints the
//! peaks of the residuals and the final position, which the benchmark
//! script checks against `fdic simulate` before comparing times.

use fdic_runtime::integrate::{Dynamics, Integrator, Method};
use fdic_runtime::monitor::Monitor;
use std::f64::consts::PI;

/// One gear stage, eq. (5)-(8), at its input scale.
struct Stage {
    j: f64,
    c: f64,
    d: f64,
    d_f: f64,
    n: f64,
    b: f64,
    eta_f: f64,
    eta_b: f64,
}

const W_S: f64 = 0.2;

fn deadzone(x: f64, w: f64) -> f64 {
    let h = 0.5 * w;
    if x > h {
        x - h
    } else if x < -h {
        x + h
    } else {
        0.0
    }
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

fn sat(x: f64, lim: f64) -> f64 {
    x.max(-lim).min(lim)
}

impl Stage {
    fn spring(&self, phi_in: f64, w_in: f64, phi: f64, w: f64) -> f64 {
        self.c * deadzone(phi_in - phi, self.b) + self.d * (w_in - w)
    }
    /// `der(w)` given the spring moment and the next element's load.
    fn accel(&self, spring: f64, w: f64, m_next: f64) -> f64 {
        let tau = m_next / self.n;
        let driving = 0.5 * (1.0 + sign(w * tau));
        let loss = ((1.0 / self.eta_f - 1.0) * driving + (1.0 - self.eta_b) * (1.0 - driving))
            * tau.abs()
            * (w / W_S).tanh();
        (spring - self.d_f * w - tau - loss) / self.j
    }
}

struct Ema {
    g1: Stage,
    g2: Stage,
    screw: Stage,
    n1: f64,
    n2: f64,
    n3: f64,
}

impl Ema {
    fn new() -> Ema {
        let (n1, n2) = (2.5, 2.0);
        let n3 = 2.0 * PI / 5e-3;
        Ema {
            g1: Stage {
                j: 5.0e-5 / (n1 * n1),
                c: 2.0e4 / (n1 * n1),
                d: 2.0 / (n1 * n1),
                d_f: 1e-3 / (n1 * n1),
                n: n1,
                b: 1.0e-3 * n1,
                eta_f: 0.98,
                eta_b: 0.98,
            },
            g2: Stage {
                j: (2.0e-4 + 2.4e-4) / (n2 * n2),
                c: 5.0e4 / (n2 * n2),
                d: 5.0 / (n2 * n2),
                d_f: 3e-3 / (n2 * n2),
                n: n2,
                b: 2.0e-3 * n2,
                eta_f: 0.98,
                eta_b: 0.98,
            },
            screw: Stage {
                j: 2.0 / (n3 * n3),
                c: 2.0e8 / (n3 * n3),
                d: 4.0e3 / (n3 * n3),
                d_f: 5e-3,
                n: n3,
                b: 10e-6 * n3,
                eta_f: 0.90,
                eta_b: 0.85,
            },
            n1,
            n2,
            n3,
        }
    }
}

/// Smoothstep of the scenario language: raised cosine from 0 at t0 to 1 at t0 + w.
fn smooth(t: f64, t0: f64, w: f64) -> f64 {
    if t <= t0 {
        0.0
    } else if t >= t0 + w {
        1.0
    } else {
        0.5 * (1.0 - (PI * (t - t0) / w).cos())
    }
}

fn x_ref(t: f64) -> f64 {
    15e-3 * smooth(t, 2.0, 0.6) - 30e-3 * smooth(t, 6.0, 1.2)
        + 15e-3 * smooth(t, 10.0, 0.6)
        + 10e-3 * (PI * (t - 12.0)).sin() * (smooth(t, 12.0, 1.0) - smooth(t, 19.0, 1.0))
}

fn m_hinge(t: f64) -> f64 {
    -200.0 * smooth(t, 0.0, 0.5)
        + 120.0 * (2.0 * PI * 0.3 * t).sin()
        + 80.0 * (2.0 * PI * 1.1 * t + 1.0).sin()
        + 40.0 * (2.0 * PI * 2.7 * t + 2.0).sin()
}

/// State: phi_M, w_M, I, g1.phi, g1.w, g2.phi, g2.w, screw.phi, screw.w,
/// x_H, v_H, phi_S, w_S, i_w, i_I.
const N: usize = 15;

/// The signals the bank samples: y_phi, y_w, y_I, y_x, U.
fn signals(e: &Ema, t: f64, x: &[f64], dx: Option<&mut [f64]>) -> [f64; 5] {
    let (phi_m, w_m, i_m) = (x[0], x[1], x[2]);
    let (p1, w1, p2, w2, p3, w3) = (x[3], x[4], x[5], x[6], x[7], x[8]);
    let (x_h, v_h, phi_s, w_s, i_w, i_i) = (x[9], x[10], x[11], x[12], x[13], x[14]);
    let x_a = p3 / e.n3;
    let r = 1.0 / (e.n1 * e.n2 * e.n3);
    // controller on the (fault-free) measurements
    let w_ref = sat(24.0 * (x_ref(t) - x_a) / r, 420.0);
    let e_w = w_ref - w_m;
    let i_ref = sat(1.22 * e_w + i_w, 75.0);
    let e_i = i_ref - i_m;
    let u = sat(2.51 * e_i + i_i, 250.0);
    if let Some(dx) = dx {
        let l = (0.075f64 * 0.075 - x_a * x_a).sqrt();
        let f_act = 1.0e8 * (x_a - l * phi_s + x_h);
        // the transmission, from the motor out
        let m1 = e.g1.spring(phi_m, w_m, p1, w1);
        let m2 = e.g2.spring(p1 / e.n1, w1 / e.n1, p2, w2);
        let m3 = e.screw.spring(p2 / e.n2, w2 / e.n2, p3, w3);
        let k_u = 0.14 * (1.0 - 0.08 * (i_m / 75.0) * (i_m / 75.0));
        let t_f = (0.08 + (0.12 - 0.08) * (-(w_m / 2.0) * (w_m / 2.0)).exp()) * (w_m / 0.2).tanh();
        dx[0] = w_m;
        dx[1] = (-2.0e-4 * w_m + k_u * i_m + 0.05 * (24.0 * phi_m).sin() - t_f - m1) / 5.0e-4;
        dx[2] = (-w_m * k_u - 0.12 * i_m + u) / 0.5e-3;
        dx[3] = w1;
        dx[4] = e.g1.accel(m1, w1, m2);
        dx[5] = w2;
        dx[6] = e.g2.accel(m2, w2, m3);
        dx[7] = w3;
        dx[8] = e.screw.accel(m3, w3, f_act);
        dx[9] = v_h;
        dx[10] = -(2.0e4 * v_h + 1.0e8 * x_h + f_act) / 10.0;
        dx[11] = w_s;
        dx[12] = (-6.5e3 * phi_s + m_hinge(t) - 100.0 * w_s + f_act * l) / 4.0;
        dx[13] = 95.8 * e_w;
        dx[14] = 603.0 * e_i;
    }
    [phi_m, w_m, i_m, x_a, u]
}

struct Sys(Ema);

impl Dynamics for Sys {
    fn dim(&self) -> usize {
        N
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        signals(&self.0, t, x, Some(dx));
        Ok(())
    }
}

fn main() {
    let duration: f64 = std::env::args()
        .nth(1)
        .map_or(20.0, |s| s.parse().expect("a duration in seconds"));
    let src = std::fs::read_to_string("models/ema.ema").expect("run from the repository root");
    let file = fdic_grammar::parse(&src).expect("parses");
    let outcome = fdic_compiler::pipeline::run(&src, &file, "PaperFast", Default::default())
        .unwrap_or_else(|_| panic!("PaperFast synthesizes"));
    let bank = fdic_compiler::bank::FilterBank::build(&outcome, &src, "bench").expect("verified");
    let ts = bank.sample_time().expect("discrete");
    let mut mon = Monitor::new(&bank).expect("a discrete bank");
    let scale: Vec<f64> = bank.inputs().iter().map(|i| i.scale).collect();
    let names: Vec<String> = bank.inputs().iter().map(|i| i.name.clone()).collect();
    let order = ["y_phi", "y_w", "y_I", "y_x", "U"];
    let pick: Vec<usize> = names
        .iter()
        .map(|n| {
            order
                .iter()
                .position(|o| o == n)
                .expect("a bank input of the benchmark")
        })
        .collect();

    let clock = std::time::Instant::now();
    let mut sys = Sys(Ema::new());
    let mut it = Integrator::new(Method::Rk4 { step: 20e-6 }, 0.0, &[0.0; N], 0);
    let samples = (duration / ts).round() as usize;
    let mut peaks = vec![0.0f64; bank.residuals().len()];
    let mut w = vec![0.0; names.len()];
    for k in 0..=samples {
        let t = k as f64 * ts;
        if k > 0 {
            it.advance(&mut sys, t).expect("integrates");
        }
        let s = signals(&sys.0, t, &it.x, None);
        for (j, &p) in pick.iter().enumerate() {
            w[j] = s[p] / scale[j];
        }
        if k == 0 {
            mon.settle(&w);
        }
        let out = mon.step(&w);
        for (p, r) in peaks.iter_mut().zip(&out.residuals) {
            *p = p.max(r.abs());
        }
    }
    let wall = clock.elapsed().as_secs_f64();
    println!(
        "hand-written: {duration} s in {wall:.3} s, {} steps; peaks |r| {}; final position {:e} m",
        it.stats.steps,
        peaks
            .iter()
            .map(|p| format!("{p:.15e}"))
            .collect::<Vec<_>>()
            .join(" "),
        it.x[7] / sys.0.n3
    );
}
