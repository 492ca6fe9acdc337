//! `DescriptorSystem`: `E λx = A x + B v`, `y = C x + D v`, continuous
//! (`λ = s`) or discrete (`λ = z`, sample time `Ts`), with named states,
//! inputs and outputs and the inputs grouped in Varga's order (controls,
//! disturbances, faults, noise, aux).

use super::complex::{solve_complex, C64};
use faer::Mat;
use serde::Serialize;

/// Column counts of the input groups, in this order: controls `u`,
/// disturbances `d`, faults `f`, noise `w`, auxiliary `aux`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct InputGroups {
    pub controls: usize,
    pub disturbances: usize,
    pub faults: usize,
    pub noise: usize,
    pub aux: usize,
}

impl InputGroups {
    pub fn total(&self) -> usize {
        self.controls + self.disturbances + self.faults + self.noise + self.aux
    }
    /// Column ranges of the groups, in order.
    pub fn ranges(&self) -> [(&'static str, std::ops::Range<usize>); 5] {
        let c = [
            self.controls,
            self.disturbances,
            self.faults,
            self.noise,
            self.aux,
        ];
        let names = ["controls", "disturbances", "faults", "noise", "aux"];
        let mut start = 0;
        std::array::from_fn(|i| {
            let r = start..start + c[i];
            start += c[i];
            (names[i], r)
        })
    }
}

#[derive(Clone, Debug)]
pub struct DescriptorSystem {
    /// `None` means `E = I`.
    pub e: Option<Mat<f64>>,
    pub a: Mat<f64>,
    pub b: Mat<f64>,
    pub c: Mat<f64>,
    pub d: Mat<f64>,
    /// `Some(Ts)` for a discrete-time system.
    pub ts: Option<f64>,
    pub state_names: Vec<String>,
    pub input_names: Vec<String>,
    pub output_names: Vec<String>,
    pub groups: InputGroups,
}

impl DescriptorSystem {
    /// A standard state-space system (`E = I`) with generated names and all inputs as controls.
    pub fn standard(a: Mat<f64>, b: Mat<f64>, c: Mat<f64>, d: Mat<f64>) -> Self {
        let (n, m, p) = (a.nrows(), b.ncols(), c.nrows());
        DescriptorSystem {
            e: None,
            a,
            b,
            c,
            d,
            ts: None,
            state_names: (1..=n).map(|i| format!("x{i}")).collect(),
            input_names: (1..=m).map(|i| format!("u{i}")).collect(),
            output_names: (1..=p).map(|i| format!("y{i}")).collect(),
            groups: InputGroups {
                controls: m,
                ..Default::default()
            },
        }
    }
    pub fn order(&self) -> usize {
        self.a.nrows()
    }
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }
    pub fn noutputs(&self) -> usize {
        self.c.nrows()
    }
    /// `E` as a matrix (identity when absent).
    pub fn e_matrix(&self) -> Mat<f64> {
        match &self.e {
            Some(e) => e.clone(),
            None => Mat::identity(self.order(), self.order()),
        }
    }

    /// `G(λ) = C (λE − A)⁻¹ B + D` at a complex point, as rows of complex numbers.
    /// Returns `None` if `λE − A` is singular (λ is a pole).
    pub fn eval(&self, lambda: C64) -> Option<Vec<Vec<C64>>> {
        let n = self.order();
        let (m, p) = (self.ninputs(), self.noutputs());
        let e_at = |i: usize, j: usize| match &self.e {
            Some(e) => e[(i, j)],
            None => f64::from(u8::from(i == j)),
        };
        // Solve on the narrower side: (λE − A) X = B, or (λE − A)ᵀ Y = Cᵀ.
        let by_outputs = p < m;
        let mut pencil = vec![vec![C64::ZERO; n]; n];
        for i in 0..n {
            for j in 0..n {
                let (r, c) = if by_outputs { (j, i) } else { (i, j) };
                pencil[i][j] = lambda * e_at(r, c) - C64::real(self.a[(r, c)]);
            }
        }
        let rhs: Vec<Vec<C64>> = if by_outputs {
            (0..n)
                .map(|i| (0..p).map(|k| C64::real(self.c[(k, i)])).collect())
                .collect()
        } else {
            (0..n)
                .map(|i| (0..m).map(|j| C64::real(self.b[(i, j)])).collect())
                .collect()
        };
        let x = solve_complex(pencil, rhs)?;
        let mut g = vec![vec![C64::ZERO; m]; p];
        for i in 0..p {
            for j in 0..m {
                let mut acc = C64::real(self.d[(i, j)]);
                for k in 0..n {
                    acc = if by_outputs {
                        acc + x[k][i] * self.b[(k, j)]
                    } else {
                        acc + x[k][j] * self.c[(i, k)]
                    };
                }
                g[i][j] = acc;
            }
        }
        Some(g)
    }

    /// Rank of `E` by singular values with threshold `tol`.
    pub fn rank_e(&self, tol: f64) -> usize {
        match &self.e {
            None => self.order(),
            Some(e) => super::linalg::rank(e.as_ref(), tol),
        }
    }
}

/// How a system's matrices are written in JSON.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MatrixLayout {
    /// An array of rows (`fdic.linearization/1`).
    Dense,
    /// `{ rows, cols, entries: [[i, j, value], ...] }` over the nonzeros
    /// (`fdic.linearization.sparse/1`), for large sparse models.
    Sparse,
}

/// A matrix written in a layout, streamed (no copy of its rows).
struct MatrixJson<'a>(&'a Mat<f64>, MatrixLayout);

struct RowJson<'a>(&'a Mat<f64>, usize);

impl Serialize for RowJson<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.0.ncols()))?;
        for j in 0..self.0.ncols() {
            seq.serialize_element(&self.0[(self.1, j)])?;
        }
        seq.end()
    }
}

impl Serialize for MatrixJson<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::{SerializeSeq, SerializeStruct};
        let m = self.0;
        match self.1 {
            MatrixLayout::Dense => {
                let mut seq = s.serialize_seq(Some(m.nrows()))?;
                for i in 0..m.nrows() {
                    seq.serialize_element(&RowJson(m, i))?;
                }
                seq.end()
            }
            MatrixLayout::Sparse => {
                struct Entries<'a>(&'a Mat<f64>);
                impl Serialize for Entries<'_> {
                    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                        let m = self.0;
                        let mut seq = s.serialize_seq(None)?;
                        for i in 0..m.nrows() {
                            for j in 0..m.ncols() {
                                let v = m[(i, j)];
                                if v != 0.0 {
                                    seq.serialize_element(&(i, j, v))?;
                                }
                            }
                        }
                        seq.end()
                    }
                }
                let mut st = s.serialize_struct("SparseMatrix", 3)?;
                st.serialize_field("rows", &m.nrows())?;
                st.serialize_field("cols", &m.ncols())?;
                st.serialize_field("entries", &Entries(m))?;
                st.end()
            }
        }
    }
}

/// A system serialized with its matrices in a layout.
pub struct SystemJson<'a> {
    pub system: &'a DescriptorSystem,
    pub layout: MatrixLayout,
}

impl Serialize for SystemJson<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let sys = self.system;
        let l = self.layout;
        let mut st = s.serialize_struct("DescriptorSystem", 11)?;
        st.serialize_field(
            "time",
            if sys.ts.is_some() {
                "discrete"
            } else {
                "continuous"
            },
        )?;
        st.serialize_field("sample_time", &sys.ts)?;
        st.serialize_field("states", &sys.state_names)?;
        st.serialize_field("inputs", &sys.input_names)?;
        st.serialize_field("outputs", &sys.output_names)?;
        st.serialize_field("input_groups", &sys.groups)?;
        st.serialize_field("E", &MatrixJson(&sys.e_matrix(), l))?;
        st.serialize_field("A", &MatrixJson(&sys.a, l))?;
        st.serialize_field("B", &MatrixJson(&sys.b, l))?;
        st.serialize_field("C", &MatrixJson(&sys.c, l))?;
        st.serialize_field("D", &MatrixJson(&sys.d, l))?;
        st.end()
    }
}

impl Serialize for DescriptorSystem {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        SystemJson {
            system: self,
            layout: MatrixLayout::Dense,
        }
        .serialize(s)
    }
}
