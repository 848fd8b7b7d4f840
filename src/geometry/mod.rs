//! The periodic box and the small vector helpers every other module shares.
//!
//! The domain is periodic in x and y (lengths `lx`, `ly`) and free in z. A node is stored once, wrapped
//! into `[0, lx) x [0, ly)`; a neighbour across a boundary is named by its index and an integer image
//! `shift = (sx, sy)`, meaning the point `r_j + (sx lx, sy ly, 0)`. Energies are then smooth functions of
//! the stored positions between re-triangulations, because a shift never changes while an edge lives.

/// A 3-vector of `f64`, the coordinate type of the kernels (plain arrays keep the kernels allocation-free
/// and the data layout that of the C ABI: node-major `xyz[3 i + d]`).
pub type Vec3 = [f64; 3];

/// The periodic box: x in `[0, lx)`, y in `[0, ly)`, z free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicBox {
    pub lx: f64,
    pub ly: f64,
}

/// Integer image offset of a periodic neighbour, in box lengths along x and y.
pub type Shift = [i32; 2];

/// An edge from node `i` to the image `r_j + shift . (lx, ly)` of node `j`.
/// Canonical form: `i < j`, or `i == j` with `shift` lexicographically positive (a node joined to its own
/// image, possible only in very small boxes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PeriodicEdge {
    pub i: u32,
    pub j: u32,
    pub shift: Shift,
}

/// A triangle of the epithelial surface: three node indices and the image shift of each, relative to a
/// common frame (the first vertex has shift `[0, 0]` in canonical form). Vertex `k` sits at
/// `r[v[k]] + shift[k] . (lx, ly)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PeriodicTriangle {
    pub v: [u32; 3],
    pub shift: [Shift; 3],
}

impl PeriodicBox {
    /// Creates a box; both lengths must be finite and positive (checked by the caller's validation).
    pub fn new(lx: f64, ly: f64) -> Self {
        PeriodicBox { lx, ly }
    }

    /// The translation of image `shift`.
    #[inline]
    pub fn offset(&self, shift: Shift) -> Vec3 {
        [shift[0] as f64 * self.lx, shift[1] as f64 * self.ly, 0.0]
    }

    /// Position of the image `shift` of point `p`.
    #[inline]
    pub fn image(&self, p: Vec3, shift: Shift) -> Vec3 {
        let o = self.offset(shift);
        [p[0] + o[0], p[1] + o[1], p[2]]
    }

    /// Wraps `p` into `[0, lx) x [0, ly)` and returns the wrapped point and the shift that was removed
    /// (`p = wrapped + shift . (lx, ly)`).
    #[inline]
    pub fn wrap(&self, p: Vec3) -> (Vec3, Shift) {
        let (x, sx) = wrap1(p[0], self.lx);
        let (y, sy) = wrap1(p[1], self.ly);
        ([x, y, p[2]], [sx, sy])
    }

    /// Whether `p` lies in `[0, lx) x [0, ly)` (z is free).
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        p[0] >= 0.0 && p[0] < self.lx && p[1] >= 0.0 && p[1] < self.ly
    }

    /// The minimum-image vector from `a` to `b`: `b - a` shifted by whole box lengths into
    /// `[-lx/2, lx/2] x [-ly/2, ly/2]`.
    #[inline]
    pub fn min_image(&self, a: Vec3, b: Vec3) -> Vec3 {
        let mut d = sub(b, a);
        d[0] -= self.lx * (d[0] / self.lx).round();
        d[1] -= self.ly * (d[1] / self.ly).round();
        d
    }
}

/// Wraps one coordinate into `[0, l)`; returns the value and the number of periods removed.
#[inline]
fn wrap1(x: f64, l: f64) -> (f64, i32) {
    if (0.0..l).contains(&x) {
        return (x, 0);
    }
    let k = (x / l).floor();
    let mut w = x - k * l;
    let mut k = k as i32;
    // Rounding can land exactly on l (for tiny negative x): fold it back to 0.
    if w >= l {
        w -= l;
        k += 1;
    }
    if w < 0.0 {
        w = 0.0;
    }
    (w, k)
}

#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_folds_into_box_and_reports_shift() {
        let b = PeriodicBox::new(8.0, 5.0);
        let (w, s) = b.wrap([-0.5, 11.0, 3.0]);
        assert_eq!(s, [-1, 2]);
        assert!((w[0] - 7.5).abs() < 1e-15 && (w[1] - 1.0).abs() < 1e-15 && w[2] == 3.0);
        let (w, s) = b.wrap([-1e-300, 0.0, 0.0]);
        assert!(b.contains(w), "{w:?} {s:?}");
    }

    #[test]
    fn min_image_is_short() {
        let b = PeriodicBox::new(8.0, 5.0);
        let d = b.min_image([0.1, 0.1, 0.0], [7.9, 4.9, 1.0]);
        assert!((d[0] + 0.2).abs() < 1e-12 && (d[1] + 0.2).abs() < 1e-12 && d[2] == 1.0);
    }
}
