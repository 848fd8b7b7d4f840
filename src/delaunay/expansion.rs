//! Shewchuk's floating-point expansion arithmetic: exact sums and products of doubles, represented as
//! non-overlapping sequences of doubles of increasing magnitude whose exact sum is the value.
//!
//! Only what the exact periodic predicates need: `two_sum`, `two_diff`, `two_product` (via fused
//! multiply-add, which is exact), growing an expansion by a double, summing two expansions, scaling an
//! expansion by a double, and the product of two expansions. Zero components are eliminated, so the sign
//! of an expansion is the sign of its last (largest) component.
//!
//! Reference: J. R. Shewchuk, "Adaptive Precision Floating-Point Arithmetic and Fast Robust Geometric
//! Predicates", Discrete & Computational Geometry 18 (1997). Correctness assumes round-to-nearest-even
//! binary64 and no overflow or underflow (coordinates of ordinary magnitude).

/// An expansion: components non-overlapping, increasing in magnitude, no zeros. Empty means zero.
pub type Expansion = Vec<f64>;

/// `a + b = x + y` exactly, with `x = fl(a + b)`.
#[inline]
pub fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    let br = b - bv;
    let ar = a - av;
    (x, ar + br)
}

/// `a - b = x + y` exactly, with `x = fl(a - b)`.
#[inline]
pub fn two_diff(a: f64, b: f64) -> (f64, f64) {
    let x = a - b;
    let bv = a - x;
    let av = x + bv;
    let br = bv - b;
    let ar = a - av;
    (x, ar + br)
}

/// `a * b = x + y` exactly, with `x = fl(a * b)`; the fused multiply-add computes the error exactly.
#[inline]
pub fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    (x, a.mul_add(b, -x))
}

/// `a + b = x + y` exactly, assuming `|a| >= |b|` (or `a == 0`).
#[inline]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    (x, b - bv)
}

/// Builds an expansion from two components `hi + lo` produced by an error-free transformation.
#[inline]
pub fn from_pair(hi: f64, lo: f64) -> Expansion {
    let mut e = Vec::with_capacity(2);
    if lo != 0.0 {
        e.push(lo);
    }
    if hi != 0.0 {
        e.push(hi);
    }
    e
}

/// `e + b` (Shewchuk's GROW-EXPANSION with zero elimination).
pub fn grow(e: &[f64], b: f64) -> Expansion {
    let mut h = Vec::with_capacity(e.len() + 1);
    let mut q = b;
    for &ei in e {
        let (s, hh) = two_sum(q, ei);
        q = s;
        if hh != 0.0 {
            h.push(hh);
        }
    }
    if q != 0.0 {
        h.push(q);
    }
    h
}

/// `h += b` in place (GROW-EXPANSION writing its output over its input: output index <= input index).
pub fn grow_into(h: &mut Expansion, b: f64) {
    let mut q = b;
    let mut w = 0;
    for i in 0..h.len() {
        let (s, hh) = two_sum(q, h[i]);
        q = s;
        if hh != 0.0 {
            h[w] = hh;
            w += 1;
        }
    }
    h.truncate(w);
    if q != 0.0 {
        h.push(q);
    }
}

/// `e + f`, by growing `e` with each component of `f` (each grow keeps the expansion non-overlapping).
pub fn sum(e: &[f64], f: &[f64]) -> Expansion {
    let (long, short) = if e.len() >= f.len() { (e, f) } else { (f, e) };
    let mut h: Expansion = Vec::with_capacity(long.len() + short.len());
    h.extend_from_slice(long);
    for &fi in short {
        grow_into(&mut h, fi);
    }
    h
}

/// `-e`.
pub fn neg(e: &[f64]) -> Expansion {
    e.iter().map(|&x| -x).collect()
}

/// `e - f`.
pub fn diff(e: &[f64], f: &[f64]) -> Expansion {
    sum(e, &neg(f))
}

/// `e * b` (Shewchuk's SCALE-EXPANSION with zero elimination).
pub fn scale(e: &[f64], b: f64) -> Expansion {
    let mut h = Vec::with_capacity(2 * e.len());
    if e.is_empty() || b == 0.0 {
        return h;
    }
    let (mut q, hh) = two_product(e[0], b);
    if hh != 0.0 {
        h.push(hh);
    }
    for &ei in &e[1..] {
        let (p1, p0) = two_product(ei, b);
        let (s, hh) = two_sum(q, p0);
        if hh != 0.0 {
            h.push(hh);
        }
        let (qq, hh) = fast_two_sum(p1, s);
        q = qq;
        if hh != 0.0 {
            h.push(hh);
        }
    }
    if q != 0.0 {
        h.push(q);
    }
    h
}

/// `e * f`: the sum of `e` scaled by each component of `f`.
pub fn mul(e: &[f64], f: &[f64]) -> Expansion {
    let (long, short) = if e.len() >= f.len() { (e, f) } else { (f, e) };
    let mut acc: Expansion = Vec::with_capacity(2 * long.len() * short.len());
    for &fi in short {
        for x in scale(long, fi) {
            grow_into(&mut acc, x);
        }
    }
    acc
}

/// The sign of an expansion: that of its largest (last) component.
#[inline]
pub fn sign(e: &[f64]) -> i32 {
    match e.last() {
        None => 0,
        Some(&x) if x > 0.0 => 1,
        Some(&x) if x < 0.0 => -1,
        _ => 0,
    }
}

/// The exact sum approximated by one double.
pub fn estimate(e: &[f64]) -> f64 {
    e.iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_free_transformations_are_exact() {
        let (x, y) = two_sum(1.0, 1e-20);
        assert_eq!((x, y), (1.0, 1e-20));
        let (x, y) = two_diff(1.0, 1e-20);
        assert_eq!((x, y), (1.0, -1e-20));
        let a = 1.0 + f64::EPSILON;
        let (x, y) = two_product(a, a);
        // (1 + e)^2 = 1 + 2e + e^2
        assert_eq!(x, 1.0 + 2.0 * f64::EPSILON);
        assert_eq!(y, f64::EPSILON * f64::EPSILON);
    }

    #[test]
    fn expansion_cancellation_is_exact() {
        // (1e16 + 1) - 1e16 - 1 = 0 exactly, (a+b)(a-b) - a^2 + b^2 = 0 exactly.
        let e = grow(&grow(&[1e16], 1.0), -1e16);
        assert_eq!(sign(&e), 1);
        assert_eq!(estimate(&e), 1.0);
        let e = grow(&e, -1.0);
        assert!(e.is_empty());
        let a = from_pair(1e8, 3.0e-9);
        let b = from_pair(7.0, 1e-17);
        let p = mul(&sum(&a, &b), &diff(&a, &b));
        let q = diff(&mul(&a, &a), &mul(&b, &b));
        assert!(diff(&p, &q).is_empty());
        // An expansion is non-overlapping and increasing.
        for w in p.windows(2) {
            assert!(w[0].abs() < w[1].abs());
        }
    }
}
