//! Exact orientation and in-sphere predicates on periodic images, with symbolic perturbation.
//!
//! A point of the covering space is `(node, offset)`, meaning `base[node] + offset . (lx, ly, lz)`. The
//! image coordinates are never rounded: a coordinate difference is
//! `(p_a - p_e)_k = (a_k - e_k) + (o_a - o_e)_k L_k`, an exact sum of two doubles each split by
//! `two_diff` / `two_product` into an expansion of at most four doubles. The determinants
//!
//! ```text
//! orient3d(a,b,c,d) = det [a-d; b-d; c-d]                         (robust's convention: > 0 when d is
//!                                                                   below the counter-clockwise a,b,c)
//! insphere(a,b,c,d,e) = det [a-e, |a-e|^2; b-e, |b-e|^2; ...]      (> 0: e inside the sphere of a
//!                                                                   positively oriented a,b,c,d)
//! ```
//!
//! are evaluated in stages: (0) a semi-static filter, on every test: the differences rounded once,
//! branch-free, their error bounded from the largest difference and the largest offset difference, and
//! the determinant's rounding from the largest difference alone (`Frame::insphere_semi_static`,
//! `Frame::orient3d_semi_static`; it certifies nearly every test of a simulation); when it cannot
//! certify the sign, (1) all offsets equal: `robust::orient3d` / `robust::insphere` on the
//! raw node coordinates (a common translation changes neither determinant); (2) a floating-point
//! evaluation carrying a rigorous running absolute error bound (every rounding of every operation is
//! bounded by `u |result|`, `u = 2^-53`, and propagated); (3) exact expansion arithmetic. The result is
//! therefore exactly the sign for the exact image points, and translating all points by whole periods
//! never changes it.
//!
//! Symbolic perturbation (Devillers & Teillaud 2011): the lifted coordinate `w_i = |p_i|^2` of point `i`
//! is raised by `eps_i > 0`, infinitesimal, with `eps_i >> eps_j` whenever key(i) > key(j), the key
//! being `(node, offset)` ordered lexicographically. Writing insphere as the 5x5 determinant with rows
//! `(x_i, y_i, z_i, w_i, 1)` (rows a,b,c,d,e in that order), its derivative in `w_i` is the cofactor
//! `(-1)^row(i) det[x,y,z,1]` of the other four rows, and `det[p,q,r,s rows of (x,y,z,1)] =
//! orient3d(p,q,r,s)`. So when the exact insphere is 0, its perturbed sign is the sign of the first
//! non-zero of, in decreasing key order of the point removed:
//!
//! ```text
//! a: -orient3d(b,c,d,e)   b: +orient3d(a,c,d,e)   c: -orient3d(a,b,d,e)
//! d: +orient3d(a,b,c,e)   e: -orient3d(a,b,c,d)
//! ```
//!
//! (the last one is non-zero for any tetrahedron a,b,c,d of the triangulation, so the perturbed
//! predicate never returns 0 there). Two distinct nodes compare by node index alone, so a node and all
//! its images are perturbed the same way relative to every other node: the perturbation is periodic.
//! Two images of one node compare by offset; lexicographic order of offsets is invariant under a common
//! translation, so this tie-break is periodic as well. (The build also rejects boxes in which a
//! triangulation sphere could carry two images of one node, see `DelaunayError::BoxTooSmall`.)

use super::bowyer_watson::{insphere_bounded, orient3d_bounded};
use super::expansion::{self as ex, Expansion};
use std::borrow::Cow;
use std::cmp::Ordering;

/// A point of the covering space: node index and integer image offset along x, y, z. The offsets are
/// stored in a byte each (a tetrahedron's four images in 32 bytes instead of 64: at 10^6 nodes the
/// triangulation's largest array); the images a build makes are at most `MAX_OFFSET` (15) periods away,
/// so that the sums and differences of a few offsets fit.
pub type Image = (u32, [i8; 3]);

/// The largest image offset a build makes (in absolute value, per axis); a margin that would need more
/// is an error (a box far smaller than the points' spacing).
pub(crate) const MAX_OFFSET: i32 = 15;

/// The largest stored offset (in absolute value): the difference of two stored offsets fits a byte.
pub(crate) const OFFSET_BOUND: i32 = 63;

/// `o` as a stored offset, when each component is within [`OFFSET_BOUND`].
#[inline]
pub(crate) fn narrow_offset(o: [i32; 3]) -> Option<[i8; 3]> {
    let fit = |x: i32| {
        (-OFFSET_BOUND..=OFFSET_BOUND)
            .contains(&x)
            .then_some(x as i8)
    };
    Some([fit(o[0])?, fit(o[1])?, fit(o[2])?])
}

/// `im` with `d` added to its x and y offsets (a renaming through wrap shifts), when the offsets stay
/// within [`OFFSET_BOUND`].
#[inline(always)]
pub(crate) fn moved_image(im: Image, d: [i32; 2]) -> Option<Image> {
    // Written out, not `im.1.map(..)`: the hot paths' array maps were calls out of line. The three
    // range tests (as `narrow_offset`'s) and-ed without short circuit: one branch, not three (the
    // connectivity's exact tests move five images each).
    let o = [
        i32::from(im.1[0]) + d[0],
        i32::from(im.1[1]) + d[1],
        i32::from(im.1[2]),
    ];
    let fits = |x: i32| (x.wrapping_add(OFFSET_BOUND) as u32) <= 2 * OFFSET_BOUND as u32;
    (fits(o[0]) & fits(o[1]) & fits(o[2])).then_some((im.0, [o[0] as i8, o[1] as i8, o[2] as i8]))
}

/// The coordinates the predicates read: base positions (nodes, then any auxiliary vertices) and the
/// three periods. The positions are borrowed where the caller keeps them anyway (the connectivity's
/// checks read the model's positions: not a copy, 24 bytes per node), owned where the frame is built
/// for a computation (`Vec` into `Cow::Owned`; `to_mut` to change one).
#[derive(Clone, Debug)]
pub struct Frame<'a> {
    pub base: Cow<'a, [[f64; 3]]>,
    pub len: [f64; 3],
    /// The x and y displacement of one z period: the image offset `(ox, oy, oz)` is the translation
    /// `(ox lx + oz sx, oy ly + oz sy, oz lz)` (a sheared 3-torus closure; see `PeriodicDelaunay`).
    pub shear: [f64; 2],
}

const U: f64 = f64::EPSILON * 0.5; // unit roundoff 2^-53

/// A floating-point value with a rigorous bound on its absolute error.
#[derive(Clone, Copy, Debug)]
struct Fe {
    v: f64,
    e: f64,
}

impl Fe {
    /// The sign if the error bound certifies it. The bound is itself computed in floating point; the
    /// relative slack (far above the few ulps its own rounding can cost) and the absolute floor (against
    /// underflow) make the test conservative.
    #[inline(always)]
    fn certain_sign(self) -> Option<i32> {
        let t = self.e * (1.0 + 1e-10) + 1e-290;
        if self.v > t {
            Some(1)
        } else if self.v < -t {
            Some(-1)
        } else {
            None
        }
    }

    /// The largest `|x|` the enclosure allows.
    #[inline(always)]
    fn max_abs(self) -> f64 {
        self.v.abs() + self.e
    }
}

/// `u x v` with error bounds.
#[inline(always)]
fn fe_cross(u: &[Fe; 3], v: &[Fe; 3]) -> [Fe; 3] {
    [
        u[1].mul(v[2]).sub(u[2].mul(v[1])),
        u[2].mul(v[0]).sub(u[0].mul(v[2])),
        u[0].mul(v[1]).sub(u[1].mul(v[0])),
    ]
}

/// The displacement (each coordinate) a value `v` of certain sign survives when every coordinate's
/// derivative is bounded so that their absolute values sum to at most `bound`: `(|v| - e) / bound`,
/// reduced by a relative `1e-9` for the rounding of this very computation, at most `top`.
#[inline]
fn tolerance(v: Fe, bound: f64, top: f64) -> f64 {
    let margin = v.v.abs() - v.e * (1.0 + 1e-10);
    if margin.is_nan() || margin <= 0.0 || !bound.is_finite() {
        return 0.0;
    }
    if bound <= 0.0 {
        return top;
    }
    (margin / bound * (1.0 - 1e-9)).min(top)
}

/// Minus the sum of the gradients in the first points: the gradient in the last one, from which they
/// are all measured.
#[inline(always)]
fn minus_sum<T: Interval>(g: &[[T; 3]]) -> [T; 3] {
    let column = |k: usize| {
        let mut s = T::exact(0.0);
        for x in g {
            s = s.add(x[k]);
        }
        s.negated()
    };
    [column(0), column(1), column(2)]
}

/// The sum of the largest absolute values an enclosed gradient allows: with every coordinate moved by
/// at most `x`, the value moves by at most `x` times this (the mean value theorem).
#[inline(always)]
fn gradient_bound(g: &[[Fe; 3]]) -> f64 {
    g.iter().flatten().map(|x| x.max_abs()).sum()
}

/// The arithmetic of the gradient enclosures, on one value ([`Fe`]) or on several side by side
/// ([`FeLanes`]: the same operations in the same order on each lane, so the same bits as [`Fe`]).
trait Interval: Copy {
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// `-x` (exact: the bound is unchanged).
    fn negated(self) -> Self;
    /// An exact constant.
    fn exact(x: f64) -> Self;
}

impl Interval for Fe {
    #[inline(always)]
    fn add(self, o: Fe) -> Fe {
        let v = self.v + o.v;
        Fe {
            v,
            e: self.e + o.e + U * v.abs(),
        }
    }
    #[inline(always)]
    fn sub(self, o: Fe) -> Fe {
        let v = self.v - o.v;
        Fe {
            v,
            e: self.e + o.e + U * v.abs(),
        }
    }
    #[inline(always)]
    fn mul(self, o: Fe) -> Fe {
        let v = self.v * o.v;
        // |x y - x' y'| <= |x| e_y + |y| e_x + e_x e_y = |x| e_y + (|y| + e_y) e_x.
        Fe {
            v,
            e: self.v.abs() * o.e + (o.v.abs() + o.e) * self.e + U * v.abs(),
        }
    }
    #[inline(always)]
    fn negated(self) -> Fe {
        Fe {
            v: -self.v,
            e: self.e,
        }
    }
    #[inline(always)]
    fn exact(x: f64) -> Fe {
        Fe { v: x, e: 0.0 }
    }
}

/// `N` independent [`Fe`] values, evaluated lane by lane with [`Fe`]'s own operations (the compiler
/// keeps the lanes in vector registers: two enclosures for about the price of one).
#[derive(Clone, Copy, Debug)]
struct FeLanes<const N: usize> {
    v: [f64; N],
    e: [f64; N],
}

impl<const N: usize> FeLanes<N> {
    #[inline(always)]
    fn of(x: [Fe; N]) -> Self {
        FeLanes {
            v: std::array::from_fn(|l| x[l].v),
            e: std::array::from_fn(|l| x[l].e),
        }
    }
}

impl<const N: usize> FeLanes<N> {
    /// Lane `l` as one [`Fe`].
    #[inline(always)]
    fn lane(&self, l: usize) -> Fe {
        Fe {
            v: self.v[l],
            e: self.e[l],
        }
    }

    /// `op` lane by lane.
    #[inline(always)]
    fn zip(self, o: Self, op: impl Fn(Fe, Fe) -> Fe) -> Self {
        FeLanes::of(std::array::from_fn(|l| op(self.lane(l), o.lane(l))))
    }
}

impl<const N: usize> Interval for FeLanes<N> {
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.zip(o, Fe::add)
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.zip(o, Fe::sub)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.zip(o, Fe::mul)
    }
    #[inline(always)]
    fn negated(self) -> Self {
        FeLanes {
            v: std::array::from_fn(|l| -self.v[l]),
            e: self.e,
        }
    }
    #[inline(always)]
    fn exact(x: f64) -> Self {
        FeLanes {
            v: [x; N],
            e: [0.0; N],
        }
    }
}

/// `|d|^2` with its error bound.
#[inline(always)]
fn lift<T: Interval>(d: &[T; 3]) -> T {
    d[0].mul(d[0]).add(d[1].mul(d[1])).add(d[2].mul(d[2]))
}

/// The 2x2 minor `x_a y_b - x_b y_a` of two rows.
#[inline(always)]
fn pair<T: Interval>(x: &[T; 4], y: &[T; 4], a: usize, b: usize) -> T {
    x[a].mul(y[b]).sub(x[b].mul(y[a]))
}

/// The row `(d, |d|^2)` of the insphere matrix.
#[inline(always)]
fn lifted_row<T: Interval>(d: &[T; 3]) -> [T; 4] {
    [d[0], d[1], d[2], lift(d)]
}

/// The six 2x2 minors of two rows, in the column pairs' order (0,1), (0,2), (0,3), (1,2), (1,3), (2,3).
#[inline(always)]
fn pair_minors<T: Interval>(x: &[T; 4], y: &[T; 4]) -> [T; 6] {
    [
        pair(x, y, 0, 1),
        pair(x, y, 0, 2),
        pair(x, y, 0, 3),
        pair(x, y, 1, 2),
        pair(x, y, 1, 3),
        pair(x, y, 2, 3),
    ]
}

/// The position of the column pair `(a, b)`, `a < b`, among the minors of [`Frame::insphere_gradient`].
#[inline(always)]
fn pair_index(a: usize, b: usize) -> usize {
    match (a, b) {
        (0, 1) => 0,
        (0, 2) => 1,
        (0, 3) => 2,
        (1, 2) => 3,
        (1, 3) => 4,
        _ => 5,
    }
}

/// The cofactor `C_ic` of the insphere matrix (see [`Frame::insphere_gradient`]).
#[inline(always)]
fn cofactor<T: Interval>(rows: &[[T; 4]; 4], s01: &[T; 6], c23: &[T; 6], i: usize, c: usize) -> T {
    const OTHER: [[usize; 3]; 4] = [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]];
    let [p, q, r] = OTHER[c];
    let (x, m) = match i {
        0 => (&rows[1], c23),
        1 => (&rows[0], c23),
        2 => (&rows[3], s01),
        _ => (&rows[2], s01),
    };
    let minor = x[p]
        .mul(m[pair_index(q, r)])
        .sub(x[q].mul(m[pair_index(p, r)]))
        .add(x[r].mul(m[pair_index(p, q)]));
    if (i + c) % 2 == 0 {
        minor
    } else {
        minor.negated()
    }
}

/// Row `i` of the insphere gradient: `C_ik + 2 C_i3 d_ik`, `k = 0, 1, 2`.
#[inline(always)]
fn gradient_row<T: Interval>(rows: &[[T; 4]; 4], s01: &[T; 6], c23: &[T; 6], i: usize) -> [T; 3] {
    let two = T::exact(2.0);
    let c3 = cofactor(rows, s01, c23, i, 3);
    [
        cofactor(rows, s01, c23, i, 0).add(two.mul(c3).mul(rows[i][0])),
        cofactor(rows, s01, c23, i, 1).add(two.mul(c3).mul(rows[i][1])),
        cofactor(rows, s01, c23, i, 2).add(two.mul(c3).mul(rows[i][2])),
    ]
}

/// The insphere gradient enclosure from the enclosed differences `r_i = p_i - e` (see
/// [`Frame::insphere_gradient`]). Cofactor `C_ic = (-1)^(i+c) M_ic`, `M_ic` the minor without row `i`
/// and column `c`, from the 2x2 minors of rows (0, 1) and of rows (2, 3): for columns `p < q < r`,
/// `M_0 = B_p c_qr - B_q c_pr + B_r c_pq` (rows B, C, D), `M_1` the same with A, and
/// `M_2 = D_p s_qr - D_q s_pr + D_r s_pq` (rows A, B, D), `M_3` the same with C. Written out so that
/// every operation inlines (the speed of a certificate's renewal is mostly this function's).
#[inline(always)]
fn insphere_gradient_of<T: Interval>(r: &[[T; 3]; 4]) -> [[T; 3]; 5] {
    let rows: [[T; 4]; 4] = [
        lifted_row(&r[0]),
        lifted_row(&r[1]),
        lifted_row(&r[2]),
        lifted_row(&r[3]),
    ];
    let s01 = pair_minors(&rows[0], &rows[1]);
    let c23 = pair_minors(&rows[2], &rows[3]);
    let g = [
        gradient_row(&rows, &s01, &c23, 0),
        gradient_row(&rows, &s01, &c23, 1),
        gradient_row(&rows, &s01, &c23, 2),
        gradient_row(&rows, &s01, &c23, 3),
    ];
    [g[0], g[1], g[2], g[3], minus_sum(&g)]
}

/// `orient3d` of the rows `d_i` against the origin, evaluated as `orient3d_bounded` does (the same
/// operations in the same order, without its bound).
#[inline(always)]
fn orient3d_det(d: [[f64; 3]; 3]) -> f64 {
    let [[adx, ady, adz], [bdx, bdy, bdz], [cdx, cdy, cdz]] = d;
    adz * (bdx * cdy - cdx * bdy) + bdz * (cdx * ady - adx * cdy) + cdz * (adx * bdy - bdx * ady)
}

/// `insphere` of the rows `d_i` against the origin, evaluated as [`insphere_bounded`] does (the same
/// operations in the same order, without its bound).
#[inline(always)]
fn insphere_det(d: [[f64; 3]; 4]) -> f64 {
    let [[aex, aey, aez], [bex, bey, bez], [cex, cey, cez], [dex, dey, dez]] = d;
    let ab = aex * bey - bex * aey;
    let bc = bex * cey - cex * bey;
    let cd = cex * dey - dex * cey;
    let da = dex * aey - aex * dey;
    let ac = aex * cey - cex * aey;
    let bd = bex * dey - dex * bey;
    let abc = aez * bc - bez * ac + cez * ab;
    let bcd = bez * cd - cez * bd + dez * bc;
    let cda = cez * da + dez * ac + aez * cd;
    let dab = dez * ab + aez * bd + bez * da;
    let alift = aex * aex + aey * aey + aez * aez;
    let blift = bex * bex + bey * bey + bez * bez;
    let clift = cex * cex + cey * cey + cez * cez;
    let dlift = dex * dex + dey * dey + dez * dez;
    (dlift * abc - clift * dab) + (blift * cda - alift * bcd)
}

/// `(a - e) + k L` with its rounding error bound.
#[inline(always)]
fn fe_diff(a: f64, e: f64, k: i32, l: f64) -> Fe {
    let s = a - e;
    if k == 0 {
        return Fe {
            v: s,
            e: U * s.abs(),
        };
    }
    let t = k as f64 * l;
    let v = s + t;
    Fe {
        v,
        e: U * (s.abs() + t.abs() + v.abs()),
    }
}

/// `(a - e) + k L + m S` with its rounding error bound.
#[inline(always)]
fn fe_diff2(a: f64, e: f64, k: i32, l: f64, m: i32, sh: f64) -> Fe {
    if m == 0 {
        return fe_diff(a, e, k, l);
    }
    let s = a - e;
    let t1 = k as f64 * l;
    let t2 = m as f64 * sh;
    let w = s + t1;
    let v = w + t2;
    Fe {
        v,
        e: U * (s.abs() + t1.abs() + t2.abs() + w.abs() + v.abs()),
    }
}

/// `(a - e) + k L + m S` exactly.
#[inline]
fn ex_diff2(a: f64, e: f64, k: i32, l: f64, m: i32, sh: f64) -> Expansion {
    let d = ex_diff(a, e, k, l);
    if m == 0 {
        return d;
    }
    let (h, lo) = ex::two_product(m as f64, sh);
    ex::sum(&d, &ex::from_pair(h, lo))
}

/// `(a - e) + k L` exactly.
#[inline]
fn ex_diff(a: f64, e: f64, k: i32, l: f64) -> Expansion {
    let (h1, l1) = ex::two_diff(a, e);
    if k == 0 {
        return ex::from_pair(h1, l1);
    }
    let (h2, l2) = ex::two_product(k as f64, l);
    ex::sum(&ex::from_pair(h1, l1), &ex::from_pair(h2, l2))
}

#[inline]
fn sgn(x: f64) -> i32 {
    if x > 0.0 {
        1
    } else if x < 0.0 {
        -1
    } else {
        0
    }
}

#[inline]
fn c3(p: [f64; 3]) -> robust::Coord3D<f64> {
    robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

#[inline(always)]
fn fe_det3(a: &[Fe; 3], b: &[Fe; 3], c: &[Fe; 3]) -> Fe {
    let m1 = b[1].mul(c[2]).sub(b[2].mul(c[1]));
    let m2 = b[0].mul(c[2]).sub(b[2].mul(c[0]));
    let m3 = b[0].mul(c[1]).sub(b[1].mul(c[0]));
    a[0].mul(m1).sub(a[1].mul(m2)).add(a[2].mul(m3))
}

fn ex_det3(a: &[Expansion; 3], b: &[Expansion; 3], c: &[Expansion; 3]) -> Expansion {
    let m1 = ex::diff(&ex::mul(&b[1], &c[2]), &ex::mul(&b[2], &c[1]));
    let m2 = ex::diff(&ex::mul(&b[0], &c[2]), &ex::mul(&b[2], &c[0]));
    let m3 = ex::diff(&ex::mul(&b[0], &c[1]), &ex::mul(&b[1], &c[0]));
    let t = ex::diff(&ex::mul(&a[0], &m1), &ex::mul(&a[1], &m2));
    ex::sum(&t, &ex::mul(&a[2], &m3))
}

/// The offset of `p` relative to `o`'s, widened (the stored offsets are `i8`).
#[inline(always)]
fn offset_diff(p: Image, o: Image) -> [i32; 3] {
    let d = |k: usize| i32::from(p.1[k]) - i32::from(o.1[k]);
    [d(0), d(1), d(2)]
}

impl Frame<'_> {
    #[inline(always)]
    fn fe_rel(&self, p: Image, o: Image) -> [Fe; 3] {
        let (a, e) = (self.base[p.0 as usize], self.base[o.0 as usize]);
        let [dx, dy, dz] = offset_diff(p, o);
        [
            fe_diff2(a[0], e[0], dx, self.len[0], dz, self.shear[0]),
            fe_diff2(a[1], e[1], dy, self.len[1], dz, self.shear[1]),
            fe_diff(a[2], e[2], dz, self.len[2]),
        ]
    }
    #[inline]
    pub(crate) fn ex_rel(&self, p: Image, o: Image) -> [Expansion; 3] {
        let (a, e) = (self.base[p.0 as usize], self.base[o.0 as usize]);
        let [dx, dy, dz] = offset_diff(p, o);
        [
            ex_diff2(a[0], e[0], dx, self.len[0], dz, self.shear[0]),
            ex_diff2(a[1], e[1], dy, self.len[1], dz, self.shear[1]),
            ex_diff(a[2], e[2], dz, self.len[2]),
        ]
    }

    /// `p - o` in floating point (rounded; for geometry that needs no exactness).
    #[inline]
    pub fn rel_f64(&self, p: Image, o: Image) -> [f64; 3] {
        let (a, e) = (self.base[p.0 as usize], self.base[o.0 as usize]);
        let d = offset_diff(p, o);
        [
            (a[0] - e[0]) + d[0] as f64 * self.len[0] + d[2] as f64 * self.shear[0],
            (a[1] - e[1]) + d[1] as f64 * self.len[1] + d[2] as f64 * self.shear[1],
            (a[2] - e[2]) + d[2] as f64 * self.len[2],
        ]
    }

    /// The translation of an image offset.
    #[inline]
    pub fn translation(&self, o: [i32; 3]) -> [f64; 3] {
        [
            o[0] as f64 * self.len[0] + o[2] as f64 * self.shear[0],
            o[1] as f64 * self.len[1] + o[2] as f64 * self.shear[1],
            o[2] as f64 * self.len[2],
        ]
    }

    /// `fe_rel` with every coordinate difference widened by `spread`: the enclosure of the difference
    /// for every placement of the two points within `spread / 2` of theirs (each coordinate).
    #[inline(always)]
    fn fe_rel_spread(&self, p: Image, o: Image, spread: f64) -> [Fe; 3] {
        let [x, y, z] = self.fe_rel(p, o);
        let widen = |d: Fe| Fe {
            v: d.v,
            e: d.e + spread,
        };
        [widen(x), widen(y), widen(z)]
    }

    /// The sign of `orient3d(a, b, c, d)` if it is certified to be the same for every placement of the
    /// four points within `skin` of theirs (each coordinate, max norm; offsets fixed), else `None`.
    /// The floating-point evaluation carries a rigorous bound on the deviation: rounding, plus `2 skin`
    /// on every coordinate difference, propagated through the products (`|xy - x'y'| <= |x| e_y +
    /// |y| e_x + e_x e_y`).
    pub fn orient3d_stable(&self, p: [Image; 4], skin: f64) -> Option<i32> {
        let s = 2.0 * skin;
        let (a, b, c) = (
            self.fe_rel_spread(p[0], p[3], s),
            self.fe_rel_spread(p[1], p[3], s),
            self.fe_rel_spread(p[2], p[3], s),
        );
        fe_det3(&a, &b, &c).certain_sign()
    }

    /// As [`Frame::orient3d_stable`], for `insphere(a, b, c, d, e)`.
    pub fn insphere_stable(&self, p: [Image; 5], skin: f64) -> Option<i32> {
        let s = 2.0 * skin;
        let r = [0, 1, 2, 3].map(|i| self.fe_rel_spread(p[i], p[4], s));
        let l = r.map(|d| d[0].mul(d[0]).add(d[1].mul(d[1])).add(d[2].mul(d[2])));
        l[3].mul(fe_det3(&r[0], &r[1], &r[2]))
            .sub(l[2].mul(fe_det3(&r[0], &r[1], &r[3])))
            .add(l[1].mul(fe_det3(&r[0], &r[2], &r[3])))
            .sub(l[0].mul(fe_det3(&r[1], &r[2], &r[3])))
            .certain_sign()
    }

    /// How far the points of `orient3d(a, b, c, d)` can move (each coordinate, max norm) without the
    /// sign changing: `Some((sign, tol))` with `tol <= top`, or `None` when the sign is not certain at
    /// the points themselves. Rigorous by the mean value theorem: `|f(x') - f(x)| <= sum_j
    /// max_box |df/dx_j| |x'_j - x_j|`, with the gradient enclosed over the whole `top` box by the
    /// floating-point evaluation with error bounds (`fe_rel_spread`), and the value's rounding bounded.
    pub fn orient3d_tolerance(&self, p: [Image; 4], top: f64) -> Option<(i32, f64)> {
        let v = self.orient3d_value(p);
        let sign = v.certain_sign()?;
        Some((
            sign,
            tolerance(v, gradient_bound(&self.orient3d_gradient(p, top)), top),
        ))
    }

    /// The gradient of `orient3d(a, b, c, d) = det(a - d, b - d, c - d)` in the coordinates of
    /// `a, b, c, d` (`(b - d) x (c - d)`, `(c - d) x (a - d)`, `(a - d) x (b - d)`, minus their sum),
    /// enclosed over every placement of the points within `skin` of theirs (each coordinate).
    #[inline(always)]
    fn orient3d_gradient(&self, p: [Image; 4], skin: f64) -> [[Fe; 3]; 4] {
        let s = 2.0 * skin;
        let (a, b, c) = (
            self.fe_rel_spread(p[0], p[3], s),
            self.fe_rel_spread(p[1], p[3], s),
            self.fe_rel_spread(p[2], p[3], s),
        );
        let g = [fe_cross(&b, &c), fe_cross(&c, &a), fe_cross(&a, &b)];
        [g[0], g[1], g[2], minus_sum(&g)]
    }

    /// As [`Frame::orient3d_tolerance`], for `insphere(a, b, c, d, e)`: the gradient of the 4x4
    /// determinant with rows `(d_i, |d_i|^2)`, `d_i = p_i - e`, is `C_ic + 2 C_i3 d_ic` in `p_i` (`C` its
    /// cofactors) and minus their sum in `e`.
    pub fn insphere_tolerance(&self, p: [Image; 5], top: f64) -> Option<(i32, f64)> {
        let v = self.insphere_value(p);
        let sign = v.certain_sign()?;
        Some((
            sign,
            tolerance(v, gradient_bound(&self.insphere_gradient(p, top)), top),
        ))
    }

    /// The gradient of `insphere(a, b, c, d, e)` in the coordinates of `a, b, c, d, e` (see
    /// [`Frame::insphere_tolerance`]), enclosed over every placement of the points within `skin` of
    /// theirs (each coordinate), by [`insphere_gradient_of`].
    #[inline(always)]
    fn insphere_gradient(&self, p: [Image; 5], skin: f64) -> [[Fe; 3]; 5] {
        let s = 2.0 * skin;
        insphere_gradient_of(&[
            self.fe_rel_spread(p[0], p[4], s),
            self.fe_rel_spread(p[1], p[4], s),
            self.fe_rel_spread(p[2], p[4], s),
            self.fe_rel_spread(p[3], p[4], s),
        ])
    }

    /// [`Frame::insphere_tolerance`] of `N` quintuples at once, the same result for each (bit for bit):
    /// the gradient enclosures side by side ([`FeLanes`]). Always inlined into the renewals' loop (a
    /// profile had shown it out of line there; the whole certificate's time, `certificate_time`, did
    /// not measurably change either way).
    #[inline(always)]
    pub(crate) fn insphere_tolerances<const N: usize>(
        &self,
        ps: &[[Image; 5]; N],
        top: f64,
    ) -> [Option<(i32, f64)>; N] {
        let s = 2.0 * top;
        let rel: [[[Fe; 3]; 4]; N] = std::array::from_fn(|l| {
            let p = &ps[l];
            [
                self.fe_rel_spread(p[0], p[4], s),
                self.fe_rel_spread(p[1], p[4], s),
                self.fe_rel_spread(p[2], p[4], s),
                self.fe_rel_spread(p[3], p[4], s),
            ]
        });
        let r: [[FeLanes<N>; 3]; 4] = std::array::from_fn(|i| {
            std::array::from_fn(|c| FeLanes::of(std::array::from_fn(|l| rel[l][i][c])))
        });
        let g = insphere_gradient_of(&r);
        std::array::from_fn(|l| {
            let v = self.insphere_value(ps[l]);
            let sign = v.certain_sign()?;
            // As `gradient_bound`: the same sum in the same order.
            let mut bound = 0.0;
            for x in g.iter().flatten() {
                bound += x.v[l].abs() + x.e[l];
            }
            Some((sign, tolerance(v, bound, top)))
        })
    }

    /// The gradient enclosures of [`Frame::orient3d_tolerance`] (4 points) and
    /// [`Frame::insphere_tolerance`] (5 points) over the `skin` box, as `(value, error bound)` per
    /// coordinate: every placement's exact gradient is within the bound of the value (for tests).
    #[cfg(test)]
    pub(crate) fn gradient_enclosure(&self, p: &[Image], skin: f64) -> Vec<[(f64, f64); 3]> {
        let g = match p.len() {
            4 => self
                .orient3d_gradient([p[0], p[1], p[2], p[3]], skin)
                .to_vec(),
            _ => self
                .insphere_gradient([p[0], p[1], p[2], p[3], p[4]], skin)
                .to_vec(),
        };
        g.iter().map(|x| x.map(|f| (f.v, f.e))).collect()
    }

    /// `orient3d(a, b, c, d)` on the image points in plain floating point, with a rigorous bound on its
    /// error. The coordinate differences `p_i - d` are rounded once (`fe_rel`: each within `err` of the
    /// exact one) and handed to [`orient3d_bounded`] as points against the origin, so that its own
    /// differences are exact: its stage-A term bounds the evaluation's rounding, and its input term,
    /// derived for differences that move by at most `2 delta`, bounds the effect of `err` with
    /// `delta = err / 2` (the mean value theorem on the determinant as a function of the differences).
    #[inline(always)]
    fn orient3d_value(&self, p: [Image; 4]) -> Fe {
        let (d, err) = self.rounded_differences([p[0], p[1], p[2]], p[3]);
        let (v, e) = orient3d_bounded(d[0], d[1], d[2], [0.0; 3], 0.5 * err);
        Fe { v, e }
    }

    /// The differences `p_i - o` rounded once (`fe_rel`), and the largest bound on their error.
    #[inline(always)]
    fn rounded_differences<const N: usize>(&self, p: [Image; N], o: Image) -> ([[f64; 3]; N], f64) {
        // A loop, not `p.map(..)`: the array maps of this hot path were calls out of line.
        let mut d = [[0.0; 3]; N];
        let mut err = 0.0f64;
        for (q, dq) in p.iter().zip(d.iter_mut()) {
            let r = self.fe_rel(*q, o);
            for (x, dx) in r.iter().zip(dq.iter_mut()) {
                err = err.max(x.e);
                *dx = x.v;
            }
        }
        (d, err)
    }

    /// `insphere(a, b, c, d, e)` on the image points in plain floating point, with a rigorous bound
    /// on its error, as [`Frame::orient3d_value`] (by [`insphere_bounded`]).
    #[inline(always)]
    fn insphere_value(&self, p: [Image; 5]) -> Fe {
        let (d, err) = self.rounded_differences([p[0], p[1], p[2], p[3]], p[4]);
        let (v, e) = insphere_bounded(d[0], d[1], d[2], d[3], [0.0; 3], 0.5 * err);
        Fe { v, e }
    }

    /// The differences `p_i - o` rounded, branch-free, with the largest `|rounded difference|` `m` and
    /// a bound `err` on every difference's rounding error (the semi-static filters' inputs).
    ///
    /// Each coordinate is `s + t` with `s = a - e` and `t = k L + j S` (`j` the z offset, `S` the
    /// shear; `t = k L` for z), every operation rounded: `t1 = fl(k L)`, `t2 = fl(j S)`,
    /// `t = fl(t1 + t2)`, `s = fl(a - e)`, `v = fl(s + t)`. Each rounding errs by at most `u` times the
    /// rounded result's magnitude (round to nearest in the normal range; the sums and differences of
    /// doubles that land in the subnormal range are exact), so `|v - exact| <= u (|v| + |s| + |t| + |t1| + |t2|)`. With
    /// `K = max |k|, |j|` over the test and `Λ = max(lx + |sx|, ly + |sy|, lz)`:
    /// `|t1| + |t2| <= K Λ (1 + u)`, `|t| <= K Λ (1 + u)^2`, and `|s| <= |s + t| + |t| <=
    /// |v| (1 + 2u) + |t|`; so `|v - exact| <= u (1 + u)^2 (2 |v| + 3 K Λ) <=
    /// u (2 m + 3 K Λ) (1 + 1e-10)`, the relative slack also covering this bound's own few
    /// roundings. A product `k L` or `j S` lands in the subnormal range only with a period or shear
    /// below `2^-1022` (which `build::in_range` refuses); it then errs by at most `2^-1075`, which the
    /// slack `1e-10 u (2 m + 3 K Λ)` covers unless `2 m + 3 K Λ < 2^-988`, and then every difference,
    /// error and `M` below is under `2^-987`, so that the filters' bounds, to which this error would
    /// add at most `360 M^4 2^-1074`, are far below the `1e-290` floor of `certain_sign` anyway.
    /// Finite for every accepted input (`|x| <= 1e50`, `K <= 126`).
    #[inline(always)]
    fn semi_static_differences<const N: usize>(
        &self,
        p: [Image; N],
        o: Image,
    ) -> ([[f64; 3]; N], f64, f64) {
        let e = self.base[o.0 as usize];
        let (l, sh) = (self.len, self.shear);
        let mut d = [[0.0; 3]; N];
        let (mut m, mut k) = (0.0f64, 0.0f64);
        // `if x > y { x } else { y }`, not `f64::max`: one instruction (the operands are never NaN
        // here when the result matters: a NaN difference makes the determinant NaN, never certain).
        let top = |x: f64, y: f64| if x > y { x } else { y };
        for (q, dq) in p.iter().zip(d.iter_mut()) {
            let a = self.base[q.0 as usize];
            let [ox, oy, oz] = offset_diff(*q, o);
            let (ox, oy, oz) = (f64::from(ox), f64::from(oy), f64::from(oz));
            *dq = [
                (a[0] - e[0]) + (ox * l[0] + oz * sh[0]),
                (a[1] - e[1]) + (oy * l[1] + oz * sh[1]),
                (a[2] - e[2]) + oz * l[2],
            ];
            m = top(top(top(m, dq[0].abs()), dq[1].abs()), dq[2].abs());
            k = top(top(top(k, ox.abs()), oy.abs()), oz.abs());
        }
        let lam = top(top(l[0] + sh[0].abs(), l[1] + sh[1].abs()), l[2]);
        (d, m, U * (2.0 * m + 3.0 * k * lam) * (1.0 + 1e-10))
    }

    /// The sign of `insphere(a, b, c, d, e)` on the exact image points when a semi-static bound
    /// certifies it, else `None` (then the other stages decide).
    ///
    /// The determinant is [`insphere_bounded`]'s evaluation on the rounded differences `d_i`
    /// ([`Frame::semi_static_differences`], `|d_ic| <= m`, each within `err` of the exact one). Its
    /// rounding, against the exact determinant of the `d_i`, is bounded level by level (bound on the
    /// magnitude, then on the accumulated error, in units of `u m^k`, first order): products
    /// `x y` (1, 1); the 2x2 minors (2, 4); the three products `z * minor` (2, 6), their sum (6, 28);
    /// the lifts `x^2 + y^2 + z^2` (3, 8); `lift * 3x3` (18, 3*28 + 6*8 + 18 = 150); the four terms'
    /// sum (72, 744). So `744 u m^5`; `1024 u m^5` covers the neglected higher-order terms and the
    /// underflow: a product that underflows errs by at most `eta = 2^-1075` absolutely, which the
    /// evaluation multiplies by at most `180 m^3 + 36 m^2 + 4` in all (the later factors), below
    /// `280 u m^5` when `m >= 1` and below `1e-290` (the floor of `certain_sign`) when `m < 1`. The
    /// input term is [`insphere_bounded`]'s: the determinant's derivative in any of the twelve
    /// differences is at most `30 M^4` along the segment to the exact ones (`M = m (1 + 4u) + err`),
    /// so `12 * 30 M^4 err`. Overflow: every intermediate is below `72 m^5 (1 + 1e-10)`, finite when
    /// `m <= 1e60` (the test refuses larger `m`; accepted inputs give `m` below `3e52`).
    #[inline(always)]
    pub(super) fn insphere_semi_static(&self, p: [Image; 5]) -> Option<i32> {
        let (d, m, err) = self.semi_static_differences([p[0], p[1], p[2], p[3]], p[4]);
        let det = insphere_det(d);
        let mm = m * (1.0 + 4.0 * U) + err;
        let m2 = mm * mm;
        let bound = m2 * m2 * (1024.0 * U * m + 360.0 * err);
        if m > 1e60 {
            return None;
        }
        Fe { v: det, e: bound }.certain_sign()
    }

    /// As [`Frame::insphere_semi_static`], for `orient3d(a, b, c, d)`: the sign when a semi-static
    /// bound certifies it, else `None`.
    ///
    /// The determinant is `orient3d_bounded`'s evaluation on the rounded differences
    /// ([`orient3d_det`]); its rounding, level by level (magnitude, accumulated error in units of
    /// `u m^k`): products (1, 1), the 2x2 minors (2, 4), `z * minor` (2, 6), the sum of three (6, 28):
    /// `28 u m^3`, and `32 u m^3` covers the higher-order terms and the underflow (at most `eta` per
    /// product, multiplied by at most `6 m + 3` in all: below `4 u m^3` when `m >= 1`, below `1e-290`
    /// when `m < 1`). The input term: each of the nine entries moves by at most `err`, with a cofactor
    /// of at most `2 M^2` along the way, so `18 M^2 err`. Intermediates stay below `6 m^3 (1 + 1e-10)`:
    /// finite for `m <= 1e60`.
    #[inline(always)]
    pub(super) fn orient3d_semi_static(&self, p: [Image; 4]) -> Option<i32> {
        let (d, m, err) = self.semi_static_differences([p[0], p[1], p[2]], p[3]);
        let det = orient3d_det(d);
        let mm = m * (1.0 + 4.0 * U) + err;
        let bound = mm * (32.0 * U * m * m + 18.0 * err * mm);
        if m > 1e60 {
            return None;
        }
        Fe { v: det, e: bound }.certain_sign()
    }

    /// Floating-point coordinates of an image (rounded; for geometry that needs no exactness).
    #[inline]
    pub fn coord(&self, p: Image) -> [f64; 3] {
        let b = self.base[p.0 as usize];
        let t = self.translation(p.1.map(i32::from));
        [b[0] + t[0], b[1] + t[1], b[2] + t[2]]
    }

    /// Exact sign of `orient3d(a, b, c, d)` on the image points.
    pub fn orient3d(&self, p: [Image; 4]) -> i32 {
        match self.orient3d_semi_static(p) {
            Some(s) => s,
            None => self.orient3d_unfiltered(p),
        }
    }

    /// [`Frame::orient3d`] past the semi-static filter (out of line, as
    /// [`Frame::insphere_unfiltered`]).
    #[inline(never)]
    fn orient3d_unfiltered(&self, p: [Image; 4]) -> i32 {
        let o = p[3].1;
        if p[0].1 == o && p[1].1 == o && p[2].1 == o {
            let b = |i: usize| c3(self.base[p[i].0 as usize]);
            return sgn(robust::orient3d(b(0), b(1), b(2), b(3)));
        }
        if let Some(s) = self.orient3d_value(p).certain_sign() {
            return s;
        }
        self.orient3d_exact(p)
    }

    /// Exact sign of `orient3d` by expansion arithmetic only (no filter, no shortcut).
    pub fn orient3d_exact(&self, p: [Image; 4]) -> i32 {
        let (a, b, c) = (
            self.ex_rel(p[0], p[3]),
            self.ex_rel(p[1], p[3]),
            self.ex_rel(p[2], p[3]),
        );
        ex::sign(&ex_det3(&a, &b, &c))
    }

    /// Exact sign of `insphere(a, b, c, d, e)` on the image points (no perturbation).
    pub fn insphere(&self, p: [Image; 5]) -> i32 {
        match self.insphere_semi_static(p) {
            Some(s) => s,
            None => self.insphere_unfiltered(p),
        }
    }

    /// [`Frame::insphere`] past the semi-static filter: the same-offset stage, the tighter bound of
    /// [`Frame::insphere_value`], the exact expansions. Out of line: inlined, its values shared
    /// registers with the filter's (spilled to the stack on the filter's path).
    #[inline(never)]
    fn insphere_unfiltered(&self, p: [Image; 5]) -> i32 {
        let o = p[4].1;
        if p[..4].iter().all(|q| q.1 == o) {
            let b = |i: usize| c3(self.base[p[i].0 as usize]);
            return sgn(robust::insphere(b(0), b(1), b(2), b(3), b(4)));
        }
        if let Some(s) = self.insphere_value(p).certain_sign() {
            return s;
        }
        self.insphere_exact(p, None)
    }

    /// Exact sign of `insphere` by expansion arithmetic. `extra_lift`, for tests, adds an explicit
    /// perturbation `eps_i - eps_e` to the lifted coordinate of rows a..d.
    pub fn insphere_exact(&self, p: [Image; 5], extra_lift: Option<&[Expansion; 4]>) -> i32 {
        let r = [0, 1, 2, 3].map(|i| self.ex_rel(p[i], p[4]));
        let mut l = [0, 1, 2, 3].map(|i| {
            let d = &r[i];
            ex::sum(
                &ex::sum(&ex::mul(&d[0], &d[0]), &ex::mul(&d[1], &d[1])),
                &ex::mul(&d[2], &d[2]),
            )
        });
        if let Some(x) = extra_lift {
            for i in 0..4 {
                l[i] = ex::sum(&l[i], &x[i]);
            }
        }
        let t1 = ex::mul(&l[3], &ex_det3(&r[0], &r[1], &r[2]));
        let t2 = ex::mul(&l[2], &ex_det3(&r[0], &r[1], &r[3]));
        let t3 = ex::mul(&l[1], &ex_det3(&r[0], &r[2], &r[3]));
        let t4 = ex::mul(&l[0], &ex_det3(&r[1], &r[2], &r[3]));
        ex::sign(&ex::diff(&ex::sum(&ex::diff(&t1, &t2), &t3), &t4))
    }

    /// Symbolically perturbed insphere (see the module comment): never 0 when `a, b, c, d` are not
    /// coplanar. `> 0` means `e` is inside the perturbed sphere of the positively oriented `a, b, c, d`.
    pub fn insphere_sos(&self, p: [Image; 5]) -> i32 {
        let s = self.insphere(p);
        if s != 0 {
            return s;
        }
        self.sos_tiebreak(p)
    }

    /// The perturbation term alone, for an exactly cospherical quintuple.
    pub fn sos_tiebreak(&self, p: [Image; 5]) -> i32 {
        let mut order = [0usize, 1, 2, 3, 4];
        order.sort_by(|&i, &j| key_cmp(p[j], p[i])); // decreasing key: the dominant perturbation first
        for &i in &order {
            let (sign, q) = match i {
                0 => (-1, [p[1], p[2], p[3], p[4]]),
                1 => (1, [p[0], p[2], p[3], p[4]]),
                2 => (-1, [p[0], p[1], p[3], p[4]]),
                3 => (1, [p[0], p[1], p[2], p[4]]),
                _ => (-1, [p[0], p[1], p[2], p[3]]),
            };
            let o = self.orient3d(q);
            if o != 0 {
                return sign * o;
            }
        }
        0
    }
}

/// The perturbation order of points: node index, then offset, lexicographically.
#[inline]
pub fn key_cmp(a: Image, b: Image) -> Ordering {
    (a.0, a.1).cmp(&(b.0, b.1))
}
