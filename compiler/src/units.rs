//! Units and dimensions. A unit expression such as `N*m*s/rad` is resolved to an
//! SI scale factor and a dimension vector over the base quantities
//! (m, kg, s, A, K, mol, cd). Radians are dimensionless, as in SI.

use fdic_grammar::ast::UnitExpr;
use fdic_grammar::{Code, Diagnostic};
use std::fmt;

/// Exponents of the SI base quantities `[m, kg, s, A, K, mol, cd]`, stored
/// doubled so that `sqrt` of an area stays exact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Dim(pub [i16; 7]);

const BASE: [&str; 7] = ["m", "kg", "s", "A", "K", "mol", "cd"];

impl Dim {
    pub const NONE: Dim = Dim([0; 7]);
    pub fn base(i: usize) -> Dim {
        let mut d = [0; 7];
        d[i] = 2;
        Dim(d)
    }
    pub fn mul(self, o: Dim) -> Dim {
        let mut d = self.0;
        for (a, b) in d.iter_mut().zip(o.0) {
            *a += b;
        }
        Dim(d)
    }
    pub fn div(self, o: Dim) -> Dim {
        self.mul(o.powi(-1))
    }
    pub fn powi(self, e: i32) -> Dim {
        Dim(self.0.map(|a| a * e as i16))
    }
    /// `self^(1/2)`, if every exponent stays an integer multiple of 1/2.
    pub fn sqrt(self) -> Option<Dim> {
        if self.0.iter().all(|a| a % 2 == 0) {
            Some(Dim(self.0.map(|a| a / 2)))
        } else {
            None
        }
    }
    /// `self^e` for a rational `e` given as f64, if the result is representable.
    pub fn powf(self, e: f64) -> Option<Dim> {
        let mut d = [0i16; 7];
        for (o, a) in d.iter_mut().zip(self.0) {
            let v = f64::from(a) * e;
            if (v - v.round()).abs() > 1e-9 {
                return None;
            }
            *o = v.round() as i16;
        }
        Some(Dim(d))
    }
    pub fn is_none(self) -> bool {
        self == Dim::NONE
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_none() {
            return write!(f, "1");
        }
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (i, &e) in self.0.iter().enumerate() {
            let show = |e: i16| {
                if e % 2 != 0 {
                    format!("{}^{}/2", BASE[i], e.abs())
                } else if e.abs() == 2 {
                    BASE[i].to_string()
                } else {
                    format!("{}^{}", BASE[i], e.abs() / 2)
                }
            };
            if e > 0 {
                num.push(show(e));
            } else if e < 0 {
                den.push(show(e));
            }
        }
        let n = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("*")
        };
        if den.is_empty() {
            write!(f, "{n}")
        } else {
            write!(f, "{n}/{}", den.join("/"))
        }
    }
}

/// A resolved unit: `value_SI = value · scale`, with dimension `dim`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit {
    pub scale: f64,
    pub dim: Dim,
}

fn d(e: [i16; 7]) -> Dim {
    Dim(e.map(|x| 2 * x))
}

/// Named units: (symbol, scale to SI, dimension [m, kg, s, A, K, mol, cd]).
fn named_units() -> Vec<(&'static str, f64, Dim)> {
    let pi = std::f64::consts::PI;
    vec![
        ("m", 1.0, d([1, 0, 0, 0, 0, 0, 0])),
        ("g", 1e-3, d([0, 1, 0, 0, 0, 0, 0])),
        ("s", 1.0, d([0, 0, 1, 0, 0, 0, 0])),
        ("A", 1.0, d([0, 0, 0, 1, 0, 0, 0])),
        ("K", 1.0, d([0, 0, 0, 0, 1, 0, 0])),
        ("mol", 1.0, d([0, 0, 0, 0, 0, 1, 0])),
        ("cd", 1.0, d([0, 0, 0, 0, 0, 0, 1])),
        ("rad", 1.0, Dim::NONE),
        ("deg", pi / 180.0, Dim::NONE),
        ("rev", 2.0 * pi, Dim::NONE),
        ("rpm", 2.0 * pi / 60.0, d([0, 0, -1, 0, 0, 0, 0])),
        ("Hz", 1.0, d([0, 0, -1, 0, 0, 0, 0])),
        ("min", 60.0, d([0, 0, 1, 0, 0, 0, 0])),
        ("h", 3600.0, d([0, 0, 1, 0, 0, 0, 0])),
        ("N", 1.0, d([1, 1, -2, 0, 0, 0, 0])),
        ("J", 1.0, d([2, 1, -2, 0, 0, 0, 0])),
        ("W", 1.0, d([2, 1, -3, 0, 0, 0, 0])),
        ("Pa", 1.0, d([-1, 1, -2, 0, 0, 0, 0])),
        ("bar", 1e5, d([-1, 1, -2, 0, 0, 0, 0])),
        ("V", 1.0, d([2, 1, -3, -1, 0, 0, 0])),
        ("Ohm", 1.0, d([2, 1, -3, -2, 0, 0, 0])),
        ("Ω", 1.0, d([2, 1, -3, -2, 0, 0, 0])),
        ("H", 1.0, d([2, 1, -2, -2, 0, 0, 0])),
        ("F", 1.0, d([-2, -1, 4, 2, 0, 0, 0])),
        ("C", 1.0, d([0, 0, 1, 1, 0, 0, 0])),
        ("Wb", 1.0, d([2, 1, -2, -1, 0, 0, 0])),
        ("T", 1.0, d([0, 1, -2, -1, 0, 0, 0])),
        ("S", 1.0, d([-2, -1, 3, 2, 0, 0, 0])),
        ("percent", 0.01, Dim::NONE),
        ("%", 0.01, Dim::NONE),
        // Litre (prefixes apply: mL, dL), and the units of flight and
        // hydraulics data sheets, exact by definition.
        ("L", 1e-3, d([3, 0, 0, 0, 0, 0, 0])),
        ("l", 1e-3, d([3, 0, 0, 0, 0, 0, 0])),
        ("mbar", 1e2, d([-1, 1, -2, 0, 0, 0, 0])),
        ("atm", 101_325.0, d([-1, 1, -2, 0, 0, 0, 0])),
        ("psi", 6_894.757_293_168_361, d([-1, 1, -2, 0, 0, 0, 0])),
        ("in", 0.0254, d([1, 0, 0, 0, 0, 0, 0])),
        ("ft", 0.3048, d([1, 0, 0, 0, 0, 0, 0])),
        ("nmi", 1852.0, d([1, 0, 0, 0, 0, 0, 0])),
        ("kn", 1852.0 / 3600.0, d([1, 0, -1, 0, 0, 0, 0])),
        ("lb", 0.453_592_37, d([0, 1, 0, 0, 0, 0, 0])),
        ("lbf", 4.448_221_615_260_5, d([1, 1, -2, 0, 0, 0, 0])),
    ]
}

const PREFIXES: &[(&str, f64)] = &[
    ("G", 1e9),
    ("M", 1e6),
    ("k", 1e3),
    ("h", 1e2),
    ("d", 1e-1),
    ("c", 1e-2),
    ("m", 1e-3),
    ("u", 1e-6),
    ("µ", 1e-6),
    ("n", 1e-9),
    ("p", 1e-12),
];

/// The SI unit a signal declared in `declared` (SI value of one declared
/// unit `scale`, dimension `dim`) is measured in: the declared unit itself
/// when its scale is 1 (`rad/s`, `N*m`), `rad` for an angle in `deg` or
/// `rev`, else the dimension's SI form; `None` when the dimension is unknown.
pub fn si_text(declared: Option<&str>, scale: f64, dim: Option<Dim>) -> Option<String> {
    match (declared, dim) {
        (Some(u), _) if scale == 1.0 => Some(u.to_string()),
        (Some(u), Some(d)) if d.is_none() && ["deg", "rev"].iter().any(|a| u.contains(a)) => {
            Some("rad".to_string())
        }
        (_, Some(d)) => Some(d.to_string()),
        (_, None) => None,
    }
}

/// Resolve one unit symbol, with an optional SI prefix (`mm`, `kN`, `mH`, `uF`).
pub fn lookup_symbol(sym: &str) -> Option<Unit> {
    let table = named_units();
    if let Some((_, s, dm)) = table.iter().find(|(n, _, _)| *n == sym) {
        return Some(Unit {
            scale: *s,
            dim: *dm,
        });
    }
    for (p, f) in PREFIXES {
        if let Some(rest) = sym.strip_prefix(p) {
            // Prefixes apply to SI-coherent units only (not deg, rpm, min, h, %).
            if matches!(
                rest,
                "deg"
                    | "rev"
                    | "rpm"
                    | "min"
                    | "h"
                    | "percent"
                    | "%"
                    | "bar"
                    | "mbar"
                    | "atm"
                    | "psi"
                    | "in"
                    | "ft"
                    | "nmi"
                    | "kn"
                    | "lb"
                    | "lbf"
            ) {
                continue;
            }
            if let Some((_, s, dm)) = table.iter().find(|(n, _, _)| *n == rest) {
                return Some(Unit {
                    scale: s * f,
                    dim: *dm,
                });
            }
        }
    }
    None
}

/// Resolve a unit expression, or a diagnostic naming the unknown symbol.
pub fn resolve(u: &UnitExpr) -> Result<Unit, Diagnostic> {
    let mut unit = Unit {
        scale: 1.0,
        dim: Dim::NONE,
    };
    for (sym, e, span) in &u.factors {
        let Some(f) = lookup_symbol(sym) else {
            let names: Vec<&str> = named_units().iter().map(|(n, _, _)| *n).collect();
            let mut d =
                Diagnostic::error(Code::UnknownUnit, *span, format!("unknown unit `{sym}`"))
                    .label("not a known unit");
            d = d.suggest(
                sym,
                names.iter().copied(),
                Some("units are SI symbols with optional prefixes (mm, kN, mH), plus rad, deg, rev, rpm, Hz, min, h, %".into()),
            );
            return Err(d);
        };
        unit.scale *= f.scale.powi(*e);
        unit.dim = unit.dim.mul(f.dim.powi(*e));
    }
    Ok(unit)
}

/// A unit written alone (a CSV header's, a bank file's: `mm`, `N*m/rad`,
/// `-`), resolved; the error says why it is not a unit.
pub fn parse_text(text: &str) -> Result<Unit, String> {
    let shown = text.escape_debug().to_string();
    let e = fdic_grammar::parse_unit(text.trim()).map_err(|_| {
        format!("`[{shown}]` is not a unit (e.g. `m`, `mm`, `N*m/rad`, `1/s`, `-`)")
    })?;
    resolve(&e).map_err(|d| format!("`[{shown}]`: {}", d.message))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symbols() {
        let mm = lookup_symbol("mm").unwrap();
        assert_eq!(mm.scale, 1e-3);
        assert_eq!(mm.dim, d([1, 0, 0, 0, 0, 0, 0]));
        let v = lookup_symbol("V").unwrap();
        let a = lookup_symbol("A").unwrap();
        let w = lookup_symbol("W").unwrap();
        assert_eq!(v.dim.mul(a.dim), w.dim);
        assert_eq!(lookup_symbol("mH").unwrap().scale, 1e-3);
        assert!(lookup_symbol("furlong").is_none());
        assert_eq!(parse_text("mm").unwrap(), mm);
        assert_eq!(parse_text("-").unwrap().dim, Dim::NONE);
        assert!(parse_text("m] = 1; } model Q { //").is_err());
        assert!(parse_text("m /* c */").is_err());
        assert_eq!(format!("{}", lookup_symbol("N").unwrap().dim), "m*kg/s^2");
        assert_eq!(
            d([2, 0, 0, 0, 0, 0, 0]).sqrt(),
            Some(d([1, 0, 0, 0, 0, 0, 0]))
        );
    }

    /// Litre and the data-sheet units against their definitions through
    /// other units: 1 L = 1 dm³, 1 psi = 1 lbf/in², 1 kn = 1 nmi/h,
    /// 1 atm = 1.01325 bar; prefixes on litre, none on the others.
    #[test]
    fn litre_and_data_sheet_units() {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        let dm = lookup_symbol("dm").unwrap();
        let l = lookup_symbol("L").unwrap();
        assert!(close(l.scale, dm.scale.powi(3)));
        assert_eq!(l.dim, dm.dim.mul(dm.dim).mul(dm.dim));
        assert_eq!(lookup_symbol("l").unwrap(), l);
        assert!(close(lookup_symbol("mL").unwrap().scale, 1e-6));
        let psi = lookup_symbol("psi").unwrap();
        let lbf = lookup_symbol("lbf").unwrap();
        let inch = lookup_symbol("in").unwrap();
        assert!(close(psi.scale, lbf.scale / (inch.scale * inch.scale)));
        assert_eq!(psi.dim, lookup_symbol("Pa").unwrap().dim);
        let kn = lookup_symbol("kn").unwrap();
        assert!(close(
            kn.scale,
            lookup_symbol("nmi").unwrap().scale / lookup_symbol("h").unwrap().scale
        ));
        assert!(close(
            lookup_symbol("atm").unwrap().scale,
            1.01325 * lookup_symbol("bar").unwrap().scale
        ));
        assert!(close(
            lookup_symbol("mbar").unwrap().scale,
            1e-3 * lookup_symbol("bar").unwrap().scale
        ));
        assert!(close(lookup_symbol("ft").unwrap().scale, 12.0 * inch.scale));
        assert_eq!(lookup_symbol("min").unwrap().scale, 60.0);
        assert!(lookup_symbol("kft").is_none() && lookup_symbol("mpsi").is_none());
    }
}
