//! Bowyer–Watson insertion of a finite point cloud (periodic images, see `build.rs`) into a bounding
//! super-tetrahedron, with exact perturbed predicates, in Hilbert-curve order.
//!
//! Topology only: tetrahedra are four cloud indices with `orient3d > 0` (robust's sign convention) and
//! the neighbour across the face opposite each vertex. The geometry comes from `predicates::Frame`.
//!
//! Speed: every predicate is first evaluated in floating point on the cloud's rounded coordinates
//! (`xyz`, one array read per vertex) with a rigorous error bound (`filtered_orient3d`,
//! `filtered_insphere`); only when the bound does not certify the sign does it go to the exact
//! evaluation on the images (`Frame::orient3d`, `Frame::insphere_sos`). The signs, and so the
//! triangulation, are the same as with the exact predicates alone.

use super::predicates::{Frame, Image};
use crate::memory::grow_if_full;

pub(crate) const NONE: u32 = u32::MAX;
const U: f64 = f64::EPSILON * 0.5;
/// Shewchuk's stage-A error bound factors (robust's `O3DERRBOUND_A`, `ISPERRBOUND_A`; `EPSILON` there is
/// the unit roundoff `2^-53`).
const O3D_A: f64 = (7.0 + 56.0 * U) * U;
const ISP_A: f64 = (16.0 + 224.0 * U) * U;

/// A triangulation of cloud points (indices into `points`).
pub struct CloudTriangulation {
    pub points: Vec<Image>,
    /// The points' coordinates, rounded: within `delta` (each coordinate) of the exact image points.
    xyz: Vec<[f64; 3]>,
    delta: f64,
    pub verts: Vec<[u32; 4]>,
    pub nbr: Vec<[u32; 4]>,
    pub alive: Vec<bool>,
    free: Vec<u32>,
    stamp: Vec<u32>,
    epoch: u32,
    last: u32,
    rng: u64,
    cavity: Vec<u32>,
    boundary: Vec<(u32, usize, u32)>,
    links: EdgeTable,
}

/// An open-addressing table from a cavity-boundary edge `(a, b)`, `a < b`, to the new tetrahedron and
/// the slot waiting for its neighbour across the face through that edge and the inserted point. Cleared
/// per insertion by the list of the slots it used.
struct EdgeTable {
    keys: Vec<u64>,
    vals: Vec<(u32, u32)>,
    used: Vec<u32>,
    mask: usize,
}

const EMPTY: u64 = u64::MAX;

impl EdgeTable {
    fn new() -> Self {
        EdgeTable {
            keys: vec![EMPTY; 64],
            vals: vec![(0, 0); 64],
            used: Vec::new(),
            mask: 63,
        }
    }

    /// Makes room for `n` keys at a load of at most 1/4, and clears the table.
    fn reset(&mut self, n: usize) {
        for &i in &self.used {
            self.keys[i as usize] = EMPTY;
        }
        self.used.clear();
        let want = (4 * n).next_power_of_two().max(64);
        if want > self.keys.len() {
            self.keys = vec![EMPTY; want];
            self.vals = vec![(0, 0); want];
            self.mask = want - 1;
        }
    }

    /// The value stored under `key`, removed; otherwise stores `val` under it and returns `None`.
    #[inline]
    fn take_or_put(&mut self, key: u64, val: (u32, u32)) -> Option<(u32, u32)> {
        let mut i = (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40) as usize & self.mask;
        loop {
            let k = self.keys[i];
            if k == key {
                // Tombstone-free removal is not needed: every key is taken at most once and the
                // table is cleared per insertion; mark the slot with a key that never occurs.
                self.keys[i] = EMPTY - 1;
                return Some(self.vals[i]);
            }
            if k == EMPTY {
                self.keys[i] = key;
                self.vals[i] = val;
                self.used.push(i as u32);
                return None;
            }
            i = (i + 1) & self.mask;
        }
    }

    /// Whether every stored key was taken (the cavity boundary was a closed surface).
    fn all_taken(&self) -> bool {
        self.used
            .iter()
            .all(|&i| self.keys[i as usize] == EMPTY - 1)
    }
}

/// The largest absolute value of a slice.
#[inline]
fn max_abs<const N: usize>(x: [f64; N]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// The sign of `det[a-d; b-d; c-d]` (robust's `orient3d`) if floating point certifies it for the exact
/// points, each within `delta` (each coordinate) of its rounded coordinates `a, b, c, d`.
///
/// Bound: Shewchuk's stage A, `(7 + 56u) u P` with `P` the permanent, covers the rounding of the
/// evaluation on the rounded coordinates; moving every coordinate difference by at most `2 delta`
/// changes the determinant by at most `9 * 2 M'^2 * 2 delta` (each of the nine entries' cofactors is at
/// most `2 M'^2`, `M'` bounding every entry along the way), by the mean value theorem.
#[inline]
pub(crate) fn filtered_orient3d(
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    d: [f64; 3],
    delta: f64,
) -> Option<i32> {
    let (det, bound) = orient3d_bounded(a, b, c, d, delta);
    certain(det, bound)
}

/// `orient3d(a, b, c, d)` evaluated in floating point on the rounded coordinates, and the bound of
/// [`filtered_orient3d`] on its distance to the exact value at the exact points.
#[inline(always)]
pub(crate) fn orient3d_bounded(
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    d: [f64; 3],
    delta: f64,
) -> (f64, f64) {
    let (adx, ady, adz) = (a[0] - d[0], a[1] - d[1], a[2] - d[2]);
    let (bdx, bdy, bdz) = (b[0] - d[0], b[1] - d[1], b[2] - d[2]);
    let (cdx, cdy, cdz) = (c[0] - d[0], c[1] - d[1], c[2] - d[2]);
    let bdxcdy = bdx * cdy;
    let cdxbdy = cdx * bdy;
    let cdxady = cdx * ady;
    let adxcdy = adx * cdy;
    let adxbdy = adx * bdy;
    let bdxady = bdx * ady;
    let det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady);
    let permanent = (bdxcdy.abs() + cdxbdy.abs()) * adz.abs()
        + (cdxady.abs() + adxcdy.abs()) * bdz.abs()
        + (adxbdy.abs() + bdxady.abs()) * cdz.abs();
    let mut bound = O3D_A * permanent;
    if delta > 0.0 {
        let m =
            max_abs([adx, ady, adz, bdx, bdy, bdz, cdx, cdy, cdz]) * (1.0 + 4.0 * U) + 2.0 * delta;
        bound += 36.0 * delta * m * m;
    }
    (det, bound)
}

/// The sign of `insphere(a, b, c, d, e)` (robust's) if floating point certifies it for the exact points,
/// each within `delta` of its rounded coordinates.
///
/// Bound: Shewchuk's stage A, `(16 + 224u) u P`, for the evaluation; for the input, each of the twelve
/// coordinate differences moves by at most `2 delta`, and the determinant's derivative in any of them
/// is at most `2 M' * 6 M'^3 + 3 * 3 M'^2 * 2 M'^2 = 30 M'^4` (the lifted entry's derivative times its
/// 3x3 cofactor, plus the three other lifted entries times the derivatives of their cofactors): in all
/// `12 * 30 M'^4 * 2 delta`.
#[inline]
pub(crate) fn filtered_insphere(
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    d: [f64; 3],
    e: [f64; 3],
    delta: f64,
) -> Option<i32> {
    let (det, bound) = insphere_bounded(a, b, c, d, e, delta);
    certain(det, bound)
}

/// `insphere(a, b, c, d, e)` evaluated in floating point on the rounded coordinates, and the bound of
/// [`filtered_insphere`] on its distance to the exact value at the exact points.
#[inline(always)]
pub(crate) fn insphere_bounded(
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    d: [f64; 3],
    e: [f64; 3],
    delta: f64,
) -> (f64, f64) {
    let (aex, aey, aez) = (a[0] - e[0], a[1] - e[1], a[2] - e[2]);
    let (bex, bey, bez) = (b[0] - e[0], b[1] - e[1], b[2] - e[2]);
    let (cex, cey, cez) = (c[0] - e[0], c[1] - e[1], c[2] - e[2]);
    let (dex, dey, dez) = (d[0] - e[0], d[1] - e[1], d[2] - e[2]);
    let aexbey = aex * bey;
    let bexaey = bex * aey;
    let ab = aexbey - bexaey;
    let bexcey = bex * cey;
    let cexbey = cex * bey;
    let bc = bexcey - cexbey;
    let cexdey = cex * dey;
    let dexcey = dex * cey;
    let cd = cexdey - dexcey;
    let dexaey = dex * aey;
    let aexdey = aex * dey;
    let da = dexaey - aexdey;
    let aexcey = aex * cey;
    let cexaey = cex * aey;
    let ac = aexcey - cexaey;
    let bexdey = bex * dey;
    let dexbey = dex * bey;
    let bd = bexdey - dexbey;
    let abc = aez * bc - bez * ac + cez * ab;
    let bcd = bez * cd - cez * bd + dez * bc;
    let cda = cez * da + dez * ac + aez * cd;
    let dab = dez * ab + aez * bd + bez * da;
    let alift = aex * aex + aey * aey + aez * aez;
    let blift = bex * bex + bey * bey + bez * bez;
    let clift = cex * cex + cey * cey + cez * cez;
    let dlift = dex * dex + dey * dey + dez * dez;
    let det = (dlift * abc - clift * dab) + (blift * cda - alift * bcd);
    let (aezp, bezp, cezp, dezp) = (aez.abs(), bez.abs(), cez.abs(), dez.abs());
    let permanent = ((cexdey.abs() + dexcey.abs()) * bezp
        + (dexbey.abs() + bexdey.abs()) * cezp
        + (bexcey.abs() + cexbey.abs()) * dezp)
        * alift
        + ((dexaey.abs() + aexdey.abs()) * cezp
            + (aexcey.abs() + cexaey.abs()) * dezp
            + (cexdey.abs() + dexcey.abs()) * aezp)
            * blift
        + ((aexbey.abs() + bexaey.abs()) * dezp
            + (bexdey.abs() + dexbey.abs()) * aezp
            + (dexaey.abs() + aexdey.abs()) * bezp)
            * clift
        + ((bexcey.abs() + cexbey.abs()) * aezp
            + (cexaey.abs() + aexcey.abs()) * bezp
            + (aexbey.abs() + bexaey.abs()) * cezp)
            * dlift;
    let mut bound = ISP_A * permanent;
    if delta > 0.0 {
        let m = max_abs([aex, aey, aez, bex, bey, bez, cex, cey, cez, dex, dey, dez])
            * (1.0 + 4.0 * U)
            + 2.0 * delta;
        let m2 = m * m;
        bound += 720.0 * delta * m2 * m2;
    }
    (det, bound)
}

/// The sign of `det` if it exceeds `bound` (itself rounded: a relative slack far above its own rounding,
/// and an absolute floor against underflow, as `predicates::Fe::certain_sign`).
#[inline]
fn certain(det: f64, bound: f64) -> Option<i32> {
    let t = bound * (1.0 + 1e-10) + 1e-290;
    if det > t {
        Some(1)
    } else if det < -t {
        Some(-1)
    } else {
        None
    }
}

/// The rounded coordinates of images (as `Frame::coord`) and a bound on their error, each coordinate.
pub(crate) fn rounded_images(f: &Frame, points: &[Image]) -> (Vec<[f64; 3]>, f64) {
    let mut delta = 0.0f64;
    let xyz = points
        .iter()
        .map(|&p| {
            let c = f.coord(p);
            if p.1 != [0, 0, 0] {
                // coord = base + translation, the translation `o L + oz S` from two products and a
                // sum: at most four roundings, each within u of a magnitude below the sum of these.
                let b = f.base[p.0 as usize];
                let o = p.1.map(|x| x as f64);
                let m = [
                    b[0].abs() + (o[0] * f.len[0]).abs() + (o[2] * f.shear[0]).abs(),
                    b[1].abs() + (o[1] * f.len[1]).abs() + (o[2] * f.shear[1]).abs(),
                    b[2].abs() + (o[2] * f.len[2]).abs(),
                ];
                delta = delta.max(4.0 * U * max_abs(m) * (1.0 + 1e-10));
            }
            c
        })
        .collect();
    (xyz, delta)
}

/// The 3D Hilbert index of a point on a `2^bits` grid (Skilling's transpose algorithm).
pub fn hilbert_index(mut x: [u32; 3], bits: u32) -> u64 {
    let m = 1u32 << (bits - 1);
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= p;
            } else {
                let t = (x[0] ^ x[i]) & p;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    for i in 1..3 {
        x[i] ^= x[i - 1];
    }
    let mut t = 0;
    q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for xi in x.iter_mut() {
        *xi ^= t;
    }
    let mut h = 0u64;
    for b in (0..bits).rev() {
        for xi in x {
            h = (h << 1) | ((xi >> b) & 1) as u64;
        }
    }
    h
}

impl CloudTriangulation {
    /// Starts from the super-tetrahedron formed by the last four entries of `points`, which must enclose
    /// every other point strictly and be positively oriented in that order.
    pub fn new(points: Vec<Image>, f: &Frame) -> Self {
        let n = points.len() as u32;
        let s = [n - 4, n - 3, n - 2, n - 1];
        let (xyz, delta) = rounded_images(f, &points);
        CloudTriangulation {
            points,
            xyz,
            delta,
            verts: vec![s],
            nbr: vec![[NONE; 4]],
            alive: vec![true],
            free: Vec::new(),
            stamp: vec![0],
            epoch: 0,
            last: 0,
            rng: 0x9E37_79B9_7F4A_7C15,
            cavity: Vec::new(),
            boundary: Vec::new(),
            links: EdgeTable::new(),
        }
    }

    #[inline]
    fn img(&self, v: u32) -> Image {
        self.points[v as usize]
    }

    #[inline]
    fn next_rand(&mut self) -> u64 {
        // xorshift64*
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Orientation of tetrahedron `t` with vertex `k` replaced by point `p`.
    #[inline]
    fn orient_replaced(&self, f: &Frame, t: u32, k: usize, p: u32) -> i32 {
        let mut v = self.verts[t as usize];
        v[k] = p;
        let x = |i: usize| self.xyz[v[i] as usize];
        if let Some(s) = filtered_orient3d(x(0), x(1), x(2), x(3), self.delta) {
            return s;
        }
        f.orient3d(v.map(|x| self.img(x)))
    }

    /// `insphere_sos` of tetrahedron `t` and point `p`.
    #[inline]
    fn insphere_sos(&self, f: &Frame, t: u32, p: u32) -> i32 {
        let v = self.verts[t as usize];
        let x = |i: u32| self.xyz[i as usize];
        if let Some(s) = filtered_insphere(x(v[0]), x(v[1]), x(v[2]), x(v[3]), x(p), self.delta) {
            return s;
        }
        let q = v.map(|x| self.img(x));
        f.insphere_sos([q[0], q[1], q[2], q[3], self.img(p)])
    }

    /// A tetrahedron whose closure contains point `p` (stochastic visibility walk from the last
    /// created tetrahedron; exhaustive search if the walk ever runs too long).
    fn locate(&mut self, f: &Frame, p: u32) -> Option<u32> {
        let mut t = self.last;
        if !self.alive[t as usize] {
            t = self.alive.iter().position(|&a| a)? as u32;
        }
        let cap = 4 * self.verts.len() + 1000;
        'walk: for _ in 0..cap {
            let start = (self.next_rand() % 4) as usize;
            for j in 0..4 {
                let k = (start + j) % 4;
                if self.orient_replaced(f, t, k, p) < 0 {
                    let nb = self.nbr[t as usize][k];
                    if nb == NONE {
                        return None; // outside the super-tetrahedron: cannot happen for a valid cloud
                    }
                    t = nb;
                    continue 'walk;
                }
            }
            return Some(t);
        }
        (0..self.verts.len() as u32).find(|&t| {
            self.alive[t as usize] && (0..4).all(|k| self.orient_replaced(f, t, k, p) >= 0)
        })
    }

    fn new_tet(&mut self, v: [u32; 4], n: [u32; 4]) -> u32 {
        if let Some(t) = self.free.pop() {
            self.verts[t as usize] = v;
            self.nbr[t as usize] = n;
            self.alive[t as usize] = true;
            t
        } else {
            // Grown by an eighth, not doubled: at most 12% of the slots unused when the last points
            // are in (doubling left up to half of them, 37 bytes each, about 6 per cloud point: the
            // construction's memory peak).
            grow_if_full(&mut self.verts, 8, 1024);
            grow_if_full(&mut self.nbr, 8, 1024);
            grow_if_full(&mut self.alive, 8, 1024);
            grow_if_full(&mut self.stamp, 8, 1024);
            self.verts.push(v);
            self.nbr.push(n);
            self.alive.push(true);
            self.stamp.push(0);
            (self.verts.len() - 1) as u32
        }
    }

    /// Gives back what only the insertions use (the rounded coordinates, 24 bytes per point, and the
    /// visit stamps, 4 per slot: at 10^5 nodes about 80 bytes per node of the construction's peak,
    /// which comes after, while the tetrahedra are extracted). Later insertions fail (return false).
    pub fn done_inserting(&mut self) {
        self.xyz = Vec::new();
        self.stamp = Vec::new();
        self.free = Vec::new();
        self.cavity = Vec::new();
        self.boundary = Vec::new();
    }

    /// Room for `more` tetrahedron slots beyond those made.
    pub fn reserve(&mut self, more: usize) {
        self.verts.reserve_exact(more);
        self.nbr.reserve_exact(more);
        self.alive.reserve_exact(more);
        self.stamp.reserve_exact(more);
    }

    /// Inserts point `p` (an index into `points`). Returns false if it could not be located (or the
    /// structure is inconsistent, which would be a bug).
    pub fn insert(&mut self, f: &Frame, p: u32) -> bool {
        if self.xyz.len() != self.points.len() {
            // After `done_inserting`.
            return false;
        }
        let Some(t0) = self.locate(f, p) else {
            return false;
        };
        // Stamps: epoch = in the cavity, epoch + 1 = tested and outside.
        self.epoch = self.epoch.wrapping_add(2);
        if self.epoch < 2 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.epoch = 2;
        }
        let (inside, outside) = (self.epoch, self.epoch + 1);
        let mut cavity = std::mem::take(&mut self.cavity);
        let mut boundary = std::mem::take(&mut self.boundary);
        cavity.clear();
        boundary.clear();
        cavity.push(t0);
        self.stamp[t0 as usize] = inside;
        let mut i = 0;
        while i < cavity.len() {
            let t = cavity[i];
            i += 1;
            for k in 0..4 {
                let nb = self.nbr[t as usize][k];
                if nb == NONE {
                    boundary.push((t, k, nb));
                    continue;
                }
                let s = self.stamp[nb as usize];
                if s == inside {
                    continue;
                }
                if s == outside {
                    boundary.push((t, k, nb));
                    continue;
                }
                if self.insphere_sos(f, nb, p) > 0 {
                    self.stamp[nb as usize] = inside;
                    cavity.push(nb);
                } else {
                    self.stamp[nb as usize] = outside;
                    boundary.push((t, k, nb));
                }
            }
        }
        let ok = self.fill(p, &cavity, &boundary);
        self.cavity = cavity;
        self.boundary = boundary;
        ok
    }

    /// Replaces the cavity by the tetrahedra joining `p` to its boundary faces.
    fn fill(&mut self, p: u32, cavity: &[u32], boundary: &[(u32, usize, u32)]) -> bool {
        self.links.reset(3 * boundary.len());
        let mut first_new = NONE;
        for &(t, k, nb) in boundary.iter() {
            let mut v = self.verts[t as usize];
            v[k] = p;
            let mut n = [NONE; 4];
            n[k] = nb;
            let nt = self.new_tet(v, n);
            self.stamp[nt as usize] = 0;
            if first_new == NONE {
                first_new = nt;
            }
            if nb != NONE {
                // Adjacency is symmetric; if it were not, the cloud is unusable (the build fails).
                let Some(slot) = self.nbr[nb as usize].iter().position(|&x| x == t) else {
                    return false;
                };
                self.nbr[nb as usize][slot] = nt;
            }
            for j in 0..4 {
                if j == k {
                    continue;
                }
                // The face opposite v[j] of the new tetrahedron contains p and the edge (a, b).
                let mut e = [0u32; 2];
                let mut c = 0;
                for (m, &vm) in v.iter().enumerate() {
                    if m != j && m != k {
                        e[c] = vm;
                        c += 1;
                    }
                }
                let key = if e[0] < e[1] {
                    (e[0] as u64) << 32 | e[1] as u64
                } else {
                    (e[1] as u64) << 32 | e[0] as u64
                };
                if let Some((ot, oj)) = self.links.take_or_put(key, (nt, j as u32)) {
                    self.nbr[nt as usize][j] = ot;
                    self.nbr[ot as usize][oj as usize] = nt;
                }
            }
        }
        if !self.links.all_taken() {
            return false; // the cavity boundary is not a closed surface: a bug
        }
        for &t in cavity.iter() {
            self.alive[t as usize] = false;
            self.free.push(t);
        }
        self.last = first_new;
        true
    }
}

#[cfg(test)]
mod filter_tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A frame with an irrational-looking box, so that image coordinates round.
    fn frame(n: usize, rng: &mut impl Rng, lattice: bool) -> Frame<'static> {
        let len = [3.0f64.sqrt() * 2.1, 5.0f64.sqrt() * 1.3, 2.7f64.sqrt()];
        let base = (0..n)
            .map(|i| {
                if lattice {
                    // Integer lattice points scaled by the box: many exactly cospherical and
                    // coplanar sets, also between images.
                    let q = [(i % 3) as f64, ((i / 3) % 3) as f64, (i / 9) as f64];
                    [
                        q[0] * len[0] / 3.0,
                        q[1] * len[1] / 3.0,
                        q[2] * len[2] / 3.0,
                    ]
                } else {
                    [0, 1, 2].map(|k| rng.random_range(0.0..len[k]))
                }
            })
            .collect();
        Frame {
            base: std::borrow::Cow::Owned(base),
            len,
            shear: crate::delaunay::shear_of(len[0], len[1]),
        }
    }

    /// Wherever the floating-point filters give a sign, it is the exact one; on exact ties (0) they
    /// give none.
    #[test]
    fn filters_agree_with_the_exact_predicates() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut decided, mut ties) = (0usize, 0usize);
        for round in 0..40 {
            let lattice = round % 2 == 0;
            let f = frame(27, &mut rng, lattice);
            // Images near one far offset: coordinates of tens of periods (the farthest an image can
            // be: `OFFSET_BOUND`; the builds make them at most `MAX_OFFSET` away), differences of
            // order one period, so that rounding the image coordinates costs more than rounding
            // differences.
            let far = [0, 1, 2].map(|_| rng.random_range(-60i8..=60));
            let pts: Vec<Image> = (0..200)
                .map(|_| {
                    let o = [0, 1, 2].map(|k| far[k] + rng.random_range(-1i8..=1));
                    (rng.random_range(0..27u32), o)
                })
                .collect();
            let (xyz, delta) = rounded_images(&f, &pts);
            assert!(delta > 0.0);
            for _ in 0..2000 {
                let ix: [usize; 5] = [0; 5].map(|_| rng.random_range(0..pts.len()));
                let p = ix.map(|i| pts[i]);
                let x = ix.map(|i| xyz[i]);
                let exact = f.orient3d([p[0], p[1], p[2], p[3]]);
                match filtered_orient3d(x[0], x[1], x[2], x[3], delta) {
                    Some(s) => {
                        assert_eq!(s, exact, "orient3d {p:?}");
                        decided += 1;
                    }
                    None => ties += (exact == 0) as usize,
                }
                let exact = f.insphere(p);
                match filtered_insphere(x[0], x[1], x[2], x[3], x[4], delta) {
                    Some(s) => {
                        assert_eq!(s, exact, "insphere {p:?}");
                        decided += 1;
                    }
                    None => ties += (exact == 0) as usize,
                }
            }
        }
        // Both outcomes are exercised: most calls decided by the filter, many exact ties left to the
        // exact arithmetic.
        assert!(decided > 100_000, "{decided} decided");
        assert!(ties > 1_000, "{ties} exact ties");
    }
}
