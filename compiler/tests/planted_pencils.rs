//! Planted-structure property tests for the pencil reductions: pencils in
//! Kronecker canonical form with known minimal indices, infinite divisors
//! and finite eigenvalues, hidden under random orthogonal transformations
//! (seeded; 1,000 pencils up to 30 rows or columns, both rank methods), and
//! the same pencils shaped as descriptor systems.
//!
//! Finite eigenvalues are planted with modulus up to about 2, pairwise at
//! least 0.3 apart. With larger moduli the structure itself becomes
//! ill-conditioned: the distance from `L_ε ⊕ J(λ)` to a pencil with a longer
//! chain and fewer eigenvalues shrinks like `|λ|^{-ε}`, and the staircase
//! residue grows accordingly (measured: 1.5e-12 after three steps with
//! |λ| = 4.6), so no default tolerance can be right for every such pencil.

use faer::Mat;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::linalg::norm_fro;
use fdic_compiler::numerics::pencil::{kronecker_form, system_zeros};
use fdic_compiler::numerics::{DescriptorSystem, RankMethod, Tolerances};

/// SplitMix64: a small deterministic generator for the test data.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unif(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn gauss(&mut self) -> f64 {
        let u1 = self.unif().max(1e-300);
        let u2 = self.unif();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
    fn orthogonal(&mut self, n: usize) -> Mat<f64> {
        if n == 0 {
            return Mat::zeros(0, 0);
        }
        let g = Mat::from_fn(n, n, |_, _| self.gauss());
        g.qr().compute_Q()
    }
}

#[derive(Debug, Default, Clone)]
struct Planted {
    a: Vec<Vec<f64>>,
    e: Vec<Vec<f64>>,
    rows: usize,
    cols: usize,
    right: Vec<usize>,
    left: Vec<usize>,
    infinite: Vec<usize>,
    finite: Vec<C64>,
}

impl Planted {
    /// Append a diagonal block with `a` and `e` given by rows.
    fn block(&mut self, a: Vec<Vec<f64>>, e: Vec<Vec<f64>>, r: usize, c: usize) {
        let (r0, c0) = (self.rows, self.cols);
        for row in self.a.iter_mut().chain(self.e.iter_mut()) {
            row.resize(c0 + c, 0.0);
        }
        for i in 0..r {
            let mut ra = vec![0.0; c0 + c];
            let mut re = vec![0.0; c0 + c];
            ra[c0..c0 + c].copy_from_slice(&a[i][..c]);
            re[c0..c0 + c].copy_from_slice(&e[i][..c]);
            self.a.push(ra);
            self.e.push(re);
        }
        self.rows = r0 + r;
        self.cols = c0 + c;
    }
    fn l_right(&mut self, eps: usize) {
        let a = (0..eps)
            .map(|i| (0..=eps).map(|j| f64::from(j == i + 1)).collect())
            .collect();
        let e = (0..eps)
            .map(|i| (0..=eps).map(|j| f64::from(j == i)).collect())
            .collect();
        self.block(a, e, eps, eps + 1);
        self.right.push(eps);
    }
    fn l_left(&mut self, eta: usize) {
        let a = (0..=eta)
            .map(|i| (0..eta).map(|j| f64::from(i == j + 1)).collect())
            .collect();
        let e = (0..=eta)
            .map(|i| (0..eta).map(|j| f64::from(i == j)).collect())
            .collect();
        self.block(a, e, eta + 1, eta);
        self.left.push(eta);
    }
    fn nilpotent(&mut self, k: usize) {
        let a = (0..k)
            .map(|i| (0..k).map(|j| f64::from(i == j)).collect())
            .collect();
        let e = (0..k)
            .map(|i| (0..k).map(|j| f64::from(j == i + 1)).collect())
            .collect();
        self.block(a, e, k, k);
        self.infinite.push(k);
    }
    fn real(&mut self, mu: f64) {
        self.block(vec![vec![mu]], vec![vec![1.0]], 1, 1);
        self.finite.push(C64::real(mu));
    }
    fn pair(&mut self, re: f64, im: f64) {
        self.block(
            vec![vec![re, im], vec![-im, re]],
            vec![vec![1., 0.], vec![0., 1.]],
            2,
            2,
        );
        self.finite.push(C64::new(re, im));
        self.finite.push(C64::new(re, -im));
    }
    fn zero_rows(&self) -> Vec<usize> {
        (0..self.rows)
            .filter(|&i| self.e[i].iter().all(|&x| x == 0.0))
            .collect()
    }
    fn zero_cols(&self) -> Vec<usize> {
        (0..self.cols)
            .filter(|&j| self.e.iter().all(|r| r[j] == 0.0))
            .collect()
    }
}

/// A random planted pencil of at most `max_dim` rows and columns.
fn planted(rng: &mut Rng, max_dim: usize) -> Planted {
    let mut p = Planted::default();
    let nblocks = rng.below(9);
    let mut eig: Vec<C64> = Vec::new();
    for _ in 0..nblocks {
        let kind = rng.below(5);
        let (dr, dc) = match kind {
            0 => {
                let k = rng.below(4);
                (k, k + 1)
            }
            1 => {
                let k = rng.below(4);
                (k + 1, k)
            }
            2 => {
                let k = 1 + rng.below(3);
                (k, k)
            }
            3 => (1, 1),
            _ => (2, 2),
        };
        if p.rows + dr > max_dim || p.cols + dc > max_dim {
            continue;
        }
        match kind {
            0 => p.l_right(dc - 1),
            1 => p.l_left(dr - 1),
            2 => p.nilpotent(dr),
            _ => {
                // Distinct, well separated finite eigenvalues.
                let mut tries = 0;
                loop {
                    tries += 1;
                    let z = if kind == 3 {
                        C64::real(-2.0 + 4.0 * rng.unif())
                    } else {
                        C64::new(-1.5 + 3.0 * rng.unif(), 0.3 + 1.2 * rng.unif())
                    };
                    let far = eig
                        .iter()
                        .all(|w| (*w - z).abs() > 0.3 && (*w - C64::new(z.re, -z.im)).abs() > 0.3);
                    if far {
                        eig.push(z);
                        if kind == 3 {
                            p.real(z.re);
                        } else {
                            p.pair(z.re, z.im);
                        }
                        break;
                    }
                    if tries > 20 {
                        break;
                    }
                }
            }
        }
    }
    p.right.sort_unstable();
    p.left.sort_unstable();
    p.infinite.sort_unstable();
    p
}

fn to_mat(rows: &[Vec<f64>], r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| rows[i][j])
}

mod common;
use common::eig_distance;

fn tolerances(method: RankMethod) -> Tolerances {
    Tolerances {
        rank: method,
        ..Tolerances::default()
    }
}

#[test]
fn planted_kronecker_structure_is_recovered() {
    let mut rng = Rng(0x5EED_2026_1214);
    let mut shapes = [0usize; 4]; // empty, square, tall, wide
    for case in 0..1000 {
        let p = planted(&mut rng, 30);
        shapes[match p.rows.cmp(&p.cols) {
            _ if p.rows == 0 && p.cols == 0 => 0,
            std::cmp::Ordering::Equal => 1,
            std::cmp::Ordering::Greater => 2,
            std::cmp::Ordering::Less => 3,
        }] += 1;
        let u = rng.orthogonal(p.rows);
        let v = rng.orthogonal(p.cols);
        let a = &u * to_mat(&p.a, p.rows, p.cols) * v.transpose();
        let e = &u * to_mat(&p.e, p.rows, p.cols) * v.transpose();
        for method in [RankMethod::Svd, RankMethod::ColumnPivotedQr] {
            let f = kronecker_form(a.as_ref(), e.as_ref(), &tolerances(method));
            let s = &f.structure;
            let ctx = format!("case {case} ({method:?}): planted {p:?}\n got {s:?}");
            assert_eq!(s.right_indices, p.right, "{ctx}");
            assert_eq!(s.left_indices, p.left, "{ctx}");
            assert_eq!(s.infinite_divisors, p.infinite, "{ctx}");
            assert_eq!(s.normal_rank, p.cols - p.right.len(), "{ctx}");
            assert_eq!(s.normal_rank, p.rows - p.left.len(), "{ctx}");
            let d = eig_distance(&s.finite_eigenvalues, &p.finite);
            assert!(d < 1e-8, "{ctx}\n eigenvalue error {d:e}");
            // Transformations: ‖QᵀAZ − Ã‖ and ‖QᵀEZ − Ẽ‖ relative to ‖A − λE‖.
            let scale = norm_fro(a.as_ref()).max(norm_fro(e.as_ref())).max(1e-300);
            let ra = f.q.transpose() * &a * &f.z - &f.a;
            let re = f.q.transpose() * &e * &f.z - &f.e;
            let err = norm_fro(ra.as_ref()).max(norm_fro(re.as_ref())) / scale;
            assert!(err <= 1e-12, "{ctx}\n transformation residual {err:e}");
            let qo = f.q.transpose() * &f.q - Mat::<f64>::identity(p.rows, p.rows);
            let zo = f.z.transpose() * &f.z - Mat::<f64>::identity(p.cols, p.cols);
            assert!(
                norm_fro(qo.as_ref()) < 1e-12 && norm_fro(zo.as_ref()) < 1e-12,
                "{ctx}"
            );
        }
    }
    assert!(shapes.iter().all(|&k| k > 0), "shapes covered: {shapes:?}");
}

/// The same planted pencils shaped as descriptor systems `[A − λE, B; C, D]`:
/// zero columns and rows of the canonical `E` become inputs and outputs,
/// hidden under transformations that keep the system pencil's pattern.
#[test]
fn planted_system_zeros_and_nullspace_degrees_are_recovered() {
    let mut rng = Rng(0xD15C_0DE5);
    let mut tested = 0;
    let mut case = 0;
    while tested < 1000 {
        case += 1;
        let p = planted(&mut rng, 30);
        let (zr, zc) = (p.zero_rows(), p.zero_cols());
        // Need rows − p = cols − m with p ≤ |zr|, m ≤ |zc|.
        let diff = p.rows as isize - p.cols as isize;
        let m_lo = 0isize.max(-diff);
        let m_hi = (zc.len() as isize).min(zr.len() as isize - diff);
        if m_hi < m_lo {
            continue;
        }
        let m = (m_lo + rng.below((m_hi - m_lo + 1) as usize) as isize) as usize;
        let pp = (m as isize + diff) as usize;
        let n = p.cols - m;
        // Row order: nonzero-E rows (and unused zero rows) first, then pp zero rows as outputs.
        let out_rows: Vec<usize> = zr[zr.len() - pp..].to_vec();
        let in_cols: Vec<usize> = zc[zc.len() - m..].to_vec();
        let row_order: Vec<usize> = (0..p.rows)
            .filter(|i| !out_rows.contains(i))
            .chain(out_rows.iter().copied())
            .collect();
        let col_order: Vec<usize> = (0..p.cols)
            .filter(|j| !in_cols.contains(j))
            .chain(in_cols.iter().copied())
            .collect();
        let ak = Mat::from_fn(p.rows, p.cols, |i, j| p.a[row_order[i]][col_order[j]]);
        let ek = Mat::from_fn(p.rows, p.cols, |i, j| p.e[row_order[i]][col_order[j]]);
        let mut q = Mat::<f64>::zeros(p.rows, p.rows);
        q.submatrix_mut(0, 0, n, n).copy_from(&rng.orthogonal(n));
        q.submatrix_mut(n, n, pp, pp).copy_from(&rng.orthogonal(pp));
        let mut z = Mat::<f64>::zeros(p.cols, p.cols);
        z.submatrix_mut(0, 0, n, n).copy_from(&rng.orthogonal(n));
        z.submatrix_mut(n, n, m, m).copy_from(&rng.orthogonal(m));
        let a = &q * &ak * z.transpose();
        let e = &q * &ek * z.transpose();
        let mut sys = DescriptorSystem::standard(
            a.submatrix(0, 0, n, n).to_owned(),
            a.submatrix(0, n, n, m).to_owned(),
            a.submatrix(n, 0, pp, n).to_owned(),
            a.submatrix(n, n, pp, m).to_owned(),
        );
        sys.e = Some(e.submatrix(0, 0, n, n).to_owned());
        for method in [RankMethod::Svd, RankMethod::ColumnPivotedQr] {
            let zs = system_zeros(&sys, &tolerances(method));
            let ctx =
                format!("case {case} ({method:?}) n={n} m={m} p={pp}: planted {p:?}\n got {zs:?}");
            assert_eq!(zs.right_indices, p.right, "{ctx}");
            assert_eq!(zs.left_indices, p.left, "{ctx} (left nullspace degrees)");
            assert_eq!(zs.pencil.infinite_divisors, p.infinite, "{ctx}");
            assert!(eig_distance(&zs.finite, &p.finite) < 1e-8, "{ctx}");
        }
        tested += 1;
    }
}
