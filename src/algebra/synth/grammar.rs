//! The grammar of equations: numbers, variables with superscripts and subscripts, terms and
//! sides joined by relations, as nested baselines of atoms, and their LaTeX.

use rand::RngExt;

use super::random::{pick, Rng};

/// A symbol on a baseline, with nested superscript and subscript baselines (empty = none).
#[derive(Clone, Debug)]
pub(super) struct Atom {
    pub(super) class: &'static str,
    pub(super) sup: Vec<Atom>,
    pub(super) sub: Vec<Atom>,
}

fn atom(class: &'static str) -> Atom {
    Atom {
        class,
        sup: Vec::new(),
        sub: Vec::new(),
    }
}

const DIGITS: [&str; 10] = ["0", "1", "2", "3", "4", "5", "6", "7", "8", "9"];

/// A number without leading zeros; a lone `0` only where `zero` allows it (not as a coefficient).
fn number_z(rng: &mut Rng, max_digits: usize, zero: bool) -> Vec<Atom> {
    let n = pick(rng, &[(1usize, 0.55), (2, 0.3), (3, 0.15)]);
    let n = n.min(max_digits);
    if zero && n == 1 && rng.random_bool(0.08) {
        return vec![atom("0")];
    }
    (0..n)
        .map(|k| {
            atom(
                DIGITS[if k == 0 {
                    rng.random_range(1..10)
                } else {
                    rng.random_range(0..10)
                }],
            )
        })
        .collect()
}

fn number(rng: &mut Rng, max_digits: usize) -> Vec<Atom> {
    number_z(rng, max_digits, true)
}

/// A numeric exponent: mostly one digit 2..9, sometimes two digits.
fn exponent(rng: &mut Rng) -> Vec<Atom> {
    if rng.random_bool(0.1) {
        return number_z(rng, 2, false);
    }
    vec![atom(DIGITS[rng.random_range(2..10)])]
}

fn coefficient(rng: &mut Rng) -> Vec<Atom> {
    number_z(rng, 2, false)
}

fn variable(rng: &mut Rng) -> &'static str {
    pick(
        rng,
        &[
            ("x", 0.3),
            ("y", 0.14),
            ("a", 0.09),
            ("b", 0.07),
            ("n", 0.07),
            ("z", 0.06),
            ("c", 0.05),
            ("t", 0.05),
            ("k", 0.04),
            ("m", 0.04),
            ("s", 0.04),
            ("l", 0.025),
            ("o", 0.025),
        ],
    )
}

fn factor(rng: &mut Rng, depth: usize) -> Atom {
    let mut a = atom(variable(rng));
    if rng.random_bool(if depth == 0 { 0.3 } else { 0.1 }) {
        a.sup = if depth == 0 && rng.random_bool(0.12) {
            side(rng, depth + 1)
        } else if rng.random_bool(0.2) {
            vec![atom(pick(rng, &[("n", 1.0), ("k", 0.5), ("m", 0.3)]))]
        } else {
            exponent(rng)
        };
    } else if rng.random_bool(0.15) {
        a.sub = if rng.random_bool(0.7) {
            number(rng, 1)
        } else {
            vec![atom(pick(rng, &[("n", 1.0), ("k", 0.6), ("t", 0.3)]))]
        };
    }
    a
}

fn term(rng: &mut Rng, depth: usize) -> Vec<Atom> {
    let r: f64 = rng.random();
    let mut out = Vec::new();
    if r < 0.25 {
        return number(rng, 3);
    }
    if r < 0.78 || depth >= 2 {
        if rng.random_bool(0.55) {
            out.extend(coefficient(rng));
        }
        out.push(factor(rng, depth));
        if rng.random_bool(0.22) {
            out.push(factor(rng, depth));
        }
        return out;
    }
    if rng.random_bool(0.4) {
        out.extend(coefficient(rng));
    }
    let (open, close) = if rng.random_bool(0.8) {
        ("(", ")")
    } else {
        ("[", "]")
    };
    out.push(atom(open));
    out.extend(side(rng, depth + 1));
    let mut c = atom(close);
    if rng.random_bool(0.25) {
        c.sup = exponent(rng);
    }
    out.push(c);
    out
}

fn side(rng: &mut Rng, depth: usize) -> Vec<Atom> {
    let n = if depth == 0 {
        pick(rng, &[(1usize, 0.42), (2, 0.42), (3, 0.16)])
    } else {
        pick(rng, &[(2usize, 0.75), (3, 0.25)])
    };
    let mut out = Vec::new();
    if rng.random_bool(0.1) {
        out.push(atom("-"));
    }
    for k in 0..n {
        if k > 0 {
            out.push(atom(pick(
                rng,
                &[("+", 0.45), ("-", 0.35), ("\\times", 0.12), ("\\div", 0.08)],
            )));
        }
        out.extend(term(rng, depth));
    }
    out
}

pub(super) fn equation(rng: &mut Rng) -> Vec<Atom> {
    let mut eq = side(rng, 0);
    let rel = pick(
        rng,
        &[
            ("=", 0.7),
            ("\\neq", 0.05),
            ("\\lt", 0.06),
            ("\\gt", 0.06),
            ("\\leq", 0.065),
            ("\\geq", 0.065),
        ],
    );
    eq.push(atom(rel));
    if rng.random_bool(0.3) {
        eq.extend(number(rng, 2));
    } else {
        eq.extend(side(rng, 0));
    }
    eq
}

pub(super) fn count(b: &[Atom]) -> usize {
    b.iter().map(|a| 1 + count(&a.sup) + count(&a.sub)).sum()
}

pub(super) fn latex(b: &[Atom]) -> String {
    let mut s = String::new();
    for a in b {
        if !s.is_empty() && (a.class.starts_with('\\') || matches!(a.class, "+" | "-" | "=")) {
            s.push(' ');
        }
        s.push_str(a.class);
        if a.class.starts_with('\\') || matches!(a.class, "+" | "-" | "=") {
            s.push(' ');
        }
        if !a.sub.is_empty() {
            s.push_str(&format!("_{{{}}}", latex(&a.sub)));
        }
        if !a.sup.is_empty() {
            s.push_str(&format!("^{{{}}}", latex(&a.sup)));
        }
    }
    s.trim().replace("  ", " ")
}
