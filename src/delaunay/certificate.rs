//! Skin certificates: which predicates of a triangulation need re-testing after a small move.
//!
//! A maintained triangulation is Delaunay for new positions when every tetrahedron is still positively
//! oriented and every face still locally Delaunay (see `update.rs`). Testing all of them exactly every
//! step costs as much as the rest of the step. Most of them, though, are far from changing sign: at
//! reference positions `r` (where the triangulation is Delaunay), each predicate is evaluated once in
//! floating point with a rigorous enclosure of its value over every placement of the points within
//! `skin` of `r` (each coordinate, max norm; see [`Frame::orient3d_stable`]). A predicate whose sign is
//! certified over that whole box cannot change while every node stays within `skin` of its reference;
//! the others are *watched*. So, while `max_i |p_i - r_i|_inf <= skin`, the triangulation is Delaunay for
//! `p` if and only if every watched tetrahedron is positive and every watched face locally Delaunay,
//! tested exactly (with the symbolic perturbation, as always). This is the classic Verlet-skin idea made
//! exact: the result is the same as testing everything, only cheaper.
//!
//! Degenerate configurations (the exact lattice's cospherical quintuples) are never certified: they stay
//! watched, and the exact test with its tie-break decides them every time.

use super::predicates::Image;
use super::{PeriodicDelaunay, FACE};
use crate::geometry::Vec3;

/// The largest skin a certificate covers, as a fraction of the mean point spacing
/// `(lx ly lz / n)^(1/3)`: each predicate's tolerance is at most this, and a move beyond it renews the
/// certificate.
pub(crate) const TOP_SKIN: f64 = 0.02;

/// A whole renewal keeps (lowered) the tolerance of a predicate whose points the new reference
/// displaces by at most this share of it ([`PeriodicDelaunay::renew`]). Instructions counted by
/// callgrind (BENCHMARKS.md, "Session 17"): 0.5 against 0.25, 300 steps of the fixed migration from
/// its 12 h state -2.5%, the relaxation scene -2.8%, the deformable renewing tissue's first 3 h -4.7%
/// (0.125 and 0.75 did worse than 0.5 in one or both of the first two; 0.625 was better in the
/// migration, worse in the relaxation).
const KEEP_SHARE: f64 = 0.5;

/// The certificate of a triangulation: reference positions and, for every tetrahedron, the tolerance
/// of its four faces and of its orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct Certificate {
    /// Reference positions, in the triangulation's frame (its node offsets apply to them).
    pub reference: Vec<Vec3>,
    /// The largest tolerance, `TOP_SKIN` spacings.
    pub top: f64,
    /// `tol[t][k]`: how far (each coordinate) every point may move from its reference without face `k`
    /// of tetrahedron `t` ceasing to be locally Delaunay (the same from both of its tetrahedra);
    /// `tol[t][4]` the same for its positive orientation. 0 when not certified at all (degenerate).
    pub tol: Vec<[Tol; 5]>,
    /// `tmin[t]`: the smallest of `tol[t]` and of its neighbours' tolerances of their faces with `t`.
    tmin: Vec<Tol>,
    /// `nmin[i]`: the smallest `tmin` of the tetrahedra with node `i` as a vertex, but for those with a
    /// degenerate predicate (`tmin = 0`, listed in `zero`: they reach their `tmin` whatever the motion).
    /// While every node's displacement is below its `nmin` and `zero` is empty, no tetrahedron reaches
    /// its `tmin` and nothing is selected.
    nmin: Vec<Tol>,
    /// The tetrahedra with `tmin = 0`.
    zero: Vec<u32>,
    /// The tetrahedra with node `i` as a vertex: `inc[inc_start[i]..inc_start[i + 1]]`.
    inc_start: Vec<u32>,
    inc: Vec<u32>,
    /// The tetrahedra recertified by [`PeriodicDelaunay::recertify_changed`] (a repair's) since `inc`,
    /// `nmin` and `zero` were last computed in full: their vertices may have changed, so `inc` may miss
    /// them (and may list, in their slots, tetrahedra a node no longer has: harmless), and a selection
    /// that looks at the hot nodes' tetrahedra looks at these too. `nmin` and `zero` were brought up to
    /// date for them (lowered and extended only: conservative).
    fresh: Vec<u32>,
}

/// A repair's recertification updates the incidences in place (see [`Certificate::fresh`]) while the
/// tetrahedra changed since they were last computed in full are at most `1 / FRESH_SHARE` of all.
const FRESH_SHARE: usize = 16;

/// Which tetrahedra a [`Certificate::select`] looked at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scan {
    /// None: no node moved as far as the smallest tolerance of its tetrahedra.
    Nothing,
    /// Only those of the nodes that did (fewer than half the tetrahedra's count of vertex slots).
    Local,
    /// All of them.
    Full,
}

impl Certificate {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("reference", &self.reference);
        p.vec("tol", &self.tol);
        p.vec("tmin", &self.tmin);
        p.vec("nmin", &self.nmin);
        p.vec("zero", &self.zero);
        p.vec("inc_start", &self.inc_start);
        p.vec("inc", &self.inc);
        p.vec("fresh", &self.fresh);
    }

    /// The nodes whose displacement `delta` (as [`Certificate::select`] leaves it) reaches the smallest
    /// tolerance of their tetrahedra (the hot nodes: the only ones that make a selection look at a
    /// tetrahedron), and how many vertex slots of tetrahedra they have together; `None` when `delta`
    /// is not one displacement per node of this certificate.
    pub fn hot_nodes(&self, delta: &[Tol]) -> Option<(Vec<u32>, usize)> {
        if self.nmin.len() != delta.len() || self.inc_start.len() != delta.len() + 1 {
            return None;
        }
        let mut hot = Vec::new();
        let mut slots = 0;
        for (i, (&d, &m)) in delta.iter().zip(&self.nmin).enumerate() {
            if d >= m {
                hot.push(i as u32);
                slots += (self.inc_start[i + 1] - self.inc_start[i]) as usize;
            }
        }
        Some((hot, slots))
    }

    /// The predicates the current positions do not spare, into `out`: `(t, k)` ([`selected`] packs
    /// them in a word: 4 bytes each, not 8; at 10^5 nodes a transient's selection held up to 20 per
    /// node) with `k = 4` for the orientation of `t`, each face once (from the smaller of its two tetrahedra; in no particular order,
    /// and on an inconsistent complex possibly more than once).
    /// A predicate is spared when every one of its points is within its tolerance of its reference: with
    /// `delta_i` node `i`'s displacement (max norm, plus a relative `1e-6` for the rounding of
    /// `current`), the orientation of `t` is tested when `max_{i in t} delta_i >= tol`, a face when the
    /// same maximum over both of its tetrahedra is (a superset of its five points). Degenerate predicates
    /// (`tol = 0`) are always tested; the displacements are compared rounded up to a [`Tol`], as the
    /// tolerances are stored (rounded down). `delta` and `dm` are scratch. Returns how many nodes moved beyond
    /// the top skin, which tetrahedra were looked at, and how many (with repeats, for `Local`: the
    /// vertex slots of the nodes that moved).
    /// `None`, and nothing selected, when the certificate has more than 2^29 tetrahedra.
    ///
    /// Only the tetrahedra whose maximum displacement reaches their `tmin` (the smallest tolerance of
    /// their orientation and of their faces, read from either side) are looked at: a face of two
    /// tetrahedra that are both below it is spared, since its tolerance is at least each side's `tmin`.
    pub fn select(
        &self,
        tri: &PeriodicDelaunay,
        current: impl Fn(usize) -> Vec3,
        delta: &mut Vec<Tol>,
        dm: &mut Vec<Tol>,
        out: &mut Vec<u32>,
    ) -> Option<(usize, Scan, usize)> {
        self.select_scan(tri, current, delta, dm, out, true)
    }

    /// [`Certificate::select`]; with `local` false, always by looking at every tetrahedron (what the
    /// shortcuts must agree with).
    pub(crate) fn select_scan(
        &self,
        tri: &PeriodicDelaunay,
        current: impl Fn(usize) -> Vec3,
        delta: &mut Vec<Tol>,
        dm: &mut Vec<Tol>,
        out: &mut Vec<u32>,
        local: bool,
    ) -> Option<(usize, Scan, usize)> {
        out.clear();
        self.select_into(tri, current, delta, dm, out, local)
    }

    /// [`Certificate::select_scan`] into any sink (`out` is not cleared): the connectivity's check tests
    /// each item as it is selected ([`Sink`]), without listing them (at 10^5 nodes the list was 40
    /// bytes per node, and up to 80 in a transient).
    pub(crate) fn select_into(
        &self,
        tri: &PeriodicDelaunay,
        current: impl Fn(usize) -> Vec3,
        delta: &mut Vec<Tol>,
        dm: &mut Vec<Tol>,
        out: &mut impl Extend<u32>,
        local: bool,
    ) -> Option<(usize, Scan, usize)> {
        if self.tol.len() > MAX_SELECTABLE {
            return None;
        }
        delta.clear();
        let mut stale = 0;
        for (i, r) in self.reference.iter().enumerate() {
            let d = displacement(current(i), *r);
            if d > self.top {
                stale += 1;
            }
            delta.push(Tol::up(d));
        }
        let n_t = self.tol.len();
        debug_assert_eq!(self.tmin.len(), n_t);
        // A tetrahedron reaches its `tmin` only if `tmin = 0` (listed in `zero`) or through a vertex `i`
        // with `delta_i >= tmin >= nmin_i` (a hot node): when there are few, only the tetrahedra of
        // `zero` and of the hot nodes are looked at.
        let indexed =
            local && self.nmin.len() == delta.len() && self.inc_start.len() == delta.len() + 1;
        if indexed {
            // `zero` can hold slots a repair emptied or recertified since: only the live entries count
            // (a recertified one's vertices have `nmin` at most its new `tmin`, as for `fresh`).
            let mut visits = self
                .zero
                .iter()
                .filter(|&&t| (t as usize) < n_t && self.tmin[t as usize] == Tol::ZERO)
                .count();
            for (i, (&d, &m)) in delta.iter().zip(&self.nmin).enumerate() {
                if d >= m {
                    visits += (self.inc_start[i + 1] - self.inc_start[i]) as usize;
                }
            }
            // A changed tetrahedron (`fresh`) reaches its `tmin` only through a hot vertex (its
            // vertices' `nmin` are at most its `tmin`), so only when there is one is it looked at.
            if visits == 0 {
                return Some((stale, Scan::Nothing, 0));
            }
            visits += self.fresh.len();
            if 2 * visits < n_t {
                let dmax = |t: usize| f64::from(vertex_max(delta, tri.tets.tets(t)));
                let of_hot_nodes = delta
                    .iter()
                    .zip(&self.nmin)
                    .enumerate()
                    .filter(|(_, (&d, &m))| d >= m)
                    .flat_map(|(i, _)| {
                        &self.inc[self.inc_start[i] as usize..self.inc_start[i + 1] as usize]
                    });
                // `dm` marks the tetrahedra already looked at.
                dm.clear();
                dm.resize(n_t, Tol::ZERO);
                for &t in self.zero.iter().chain(of_hot_nodes).chain(&self.fresh) {
                    let t = t as usize;
                    // Entries of slots a repair emptied are skipped.
                    if t < n_t && dm[t] == Tol::ZERO {
                        dm[t] = Tol::up(1.0);
                        self.visit(tri, t, &dmax, out);
                    }
                }
                return Some((stale, Scan::Local, visits));
            }
        }
        dm.clear();
        dm.extend((0..tri.tets.len()).map(|t| vertex_max(delta, tri.tets.tets(t))));
        let dmax = |t: usize| f64::from(dm[t]);
        for t in 0..n_t {
            self.visit(tri, t, &dmax, out);
        }
        Some((stale, Scan::Full, n_t))
    }

    /// The selection of [`Certificate::select`] at tetrahedron `t`, `dmax(u)` the largest displacement
    /// of `u`'s vertices: nothing unless `t` reaches its `tmin`; then its orientation and each face
    /// whose tolerance the displacements of both sides reach, every face from its smaller tetrahedron
    /// (a face towards a smaller one that does not reach its `tmin`, and so is not looked at, is
    /// listed here).
    #[inline]
    fn visit(
        &self,
        tri: &PeriodicDelaunay,
        t: usize,
        dmax: &impl Fn(usize) -> f64,
        out: &mut impl Extend<u32>,
    ) {
        let n_t = self.tol.len();
        let hot = |t: usize, d: f64| d >= f64::from(self.tmin[t]);
        let d = dmax(t);
        if !hot(t, d) {
            return;
        }
        let l = &self.tol[t];
        for (k, &lk) in l.iter().take(4).enumerate() {
            let u = tri.adjacent.tet(t, k) as usize;
            if u >= n_t {
                // An inconsistent complex: the test reports it.
                out.extend([selected(t as u32, k as u8)]);
                continue;
            }
            let du = dmax(u);
            if u >= t {
                if d.max(du) >= f64::from(lk) {
                    out.extend([selected(t as u32, k as u8)]);
                }
            } else if !hot(u, du) && d.max(du) >= f64::from(self.tmin[u]) {
                // The face belongs to the smaller tetrahedron `u`, which is not looked at: tested
                // (from `u`) against `u`'s tolerance of it. (Below `u`'s `tmin` it cannot reach that
                // tolerance, and the face is not looked up; on an inconsistent complex `tmin` is 0.)
                let sh = tri.adjacent.shift(t, k);
                match tri
                    .adjacent
                    .back_face(u, t as u32, [-sh[0], -sh[1], -sh[2]])
                {
                    Some(j) => {
                        if d.max(du) >= f64::from(self.tol[u][j]) {
                            out.extend([selected(u as u32, j as u8)]);
                        }
                    }
                    // An inconsistent complex: every face of `u` towards `t`.
                    None => out.extend(
                        (0..4)
                            .filter(|&j| tri.adjacent.tet(u, j) as usize == t)
                            .map(|j| selected(u as u32, j as u8)),
                    ),
                }
            }
        }
        if d >= f64::from(l[4]) {
            out.extend([selected(t as u32, 4)]);
        }
    }
}

/// The most tetrahedra a selection can name (`t` and `k` of an item in one `u32`).
pub(crate) const MAX_SELECTABLE: usize = 1 << 29;

/// Predicate `k` (0-3 the faces, 4 the orientation) of tetrahedron `t < MAX_SELECTABLE`, as a
/// selection lists it: `8 t + k`, so that the items sort as the pairs `(t, k)` do.
#[inline]
pub fn selected(t: u32, k: u8) -> u32 {
    t << 3 | u32::from(k)
}

/// The pair `(t, k)` of a selected item.
#[inline]
pub fn unselected(x: u32) -> (u32, u8) {
    (x >> 3, (x & 7) as u8)
}

/// The tetrahedra a recertification computes: the listed ones, or every one (not listed).
#[derive(Clone, Copy)]
enum Slots<'a> {
    These(&'a [u32]),
    All,
}

impl Slots<'_> {
    /// How many, of `m` tetrahedra.
    fn len(self, m: usize) -> usize {
        match self {
            Slots::These(s) => s.len(),
            Slots::All => m,
        }
    }
    /// The `q`-th.
    #[inline]
    fn at(self, q: usize) -> u32 {
        match self {
            Slots::These(s) => s[q],
            Slots::All => q as u32,
        }
    }
    /// Whether they are in increasing order.
    fn sorted(self) -> bool {
        match self {
            Slots::These(s) => s.windows(2).all(|w| w[0] < w[1]),
            Slots::All => true,
        }
    }
    /// Whether `u` is one of them and comes after `t` (slots in increasing order: a face of `t` and
    /// `u` is then written by `u`, whose value overwrites `t`'s).
    fn later(self, t: usize, u: u32) -> bool {
        u as usize > t
            && match self {
                Slots::These(s) => s.binary_search(&u).is_ok(),
                Slots::All => true,
            }
    }
}

/// `|p - r|_inf`, rounded up (times `1 + 1e-6`: the differences' rounding is far below that), and
/// infinite when not a number (NaN compares false everywhere: what moved so must be tested).
#[inline]
fn displacement(p: Vec3, r: Vec3) -> f64 {
    let d = (p[0] - r[0])
        .abs()
        .max((p[1] - r[1]).abs())
        .max((p[2] - r[2]).abs())
        * (1.0 + 1e-6);
    if d.is_nan() {
        f64::INFINITY
    } else {
        d
    }
}

/// The largest displacement `delta` of the vertices of a tetrahedron.
#[inline]
fn vertex_max<T: Copy + PartialOrd>(delta: &[T], v: [u32; 4]) -> T {
    let max = |a: T, b: T| if b > a { b } else { a };
    max(
        max(delta[v[0] as usize], delta[v[1] as usize]),
        max(delta[v[2] as usize], delta[v[3] as usize]),
    )
}

/// A sink of selected items that hands each to a function (see [`Certificate::select_into`]).
pub(crate) struct Sink<F: FnMut(u32)>(pub F);

impl<F: FnMut(u32)> Extend<u32> for Sink<F> {
    #[inline]
    fn extend<I: IntoIterator<Item = u32>>(&mut self, items: I) {
        for x in items {
            (self.0)(x);
        }
    }
}

/// A tolerance, or a tetrahedron's largest displacement, in 16 bits: the upper half of an `f32`
/// (bfloat16: `f32`'s range, 8 significant bits), rounded down for a tolerance ([`Tol::down`]) and up
/// for a displacement ([`Tol::up`]), so that a displacement reaches a stored tolerance whenever the
/// exact one reaches the exact tolerance: a selection only tests more (each side gives up less than
/// 0.8% of its value; the selected predicates are tested exactly either way, so the triangulation is
/// the same). At 10^5 nodes the tolerances, the `tmin` and a full scan's maxima take 84 bytes per node
/// less than in `f32`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Tol(u16);

impl Tol {
    /// 0: not certified (degenerate), or not looked at.
    pub(crate) const ZERO: Tol = Tol(0);
    /// Infinity: above every finite `Tol`.
    pub(crate) const INFINITY: Tol = Tol(0x7f80);

    /// The largest `Tol` at most `x >= 0` (0 for a negative `x` or NaN).
    #[inline]
    pub fn down(x: f64) -> Tol {
        // Not positive, or NaN.
        if x.is_nan() || x <= 0.0 {
            return Tol::ZERO;
        }
        // `x` rounded down to an `f32` (`f > x` only when the rounding went up, and then `f > 0`),
        // then its upper half (truncation rounds a positive value down).
        let f = x as f32;
        let f = if f as f64 > x {
            f32::from_bits(f.to_bits() - 1)
        } else {
            f
        };
        Tol((f.to_bits() >> 16) as u16)
    }

    /// The smallest `Tol` at least `x >= 0` (infinite beyond `f32`'s range, and for NaN).
    #[inline]
    pub fn up(x: f64) -> Tol {
        if x.is_nan() {
            return Tol::INFINITY;
        }
        let f = x.max(0.0) as f32;
        let f = if (f as f64) < x {
            f32::from_bits(f.to_bits() + 1)
        } else {
            f
        };
        let b = f.to_bits();
        Tol(((b >> 16) + u32::from(b & 0xffff != 0)) as u16)
    }

    /// The value.
    #[inline]
    pub fn get(self) -> f32 {
        f32::from_bits(u32::from(self.0) << 16)
    }
}

impl From<Tol> for f64 {
    #[inline]
    fn from(t: Tol) -> f64 {
        f64::from(t.get())
    }
}

impl PeriodicDelaunay {
    /// The mean point spacing `(lx ly lz / n)^(1/3)`.
    pub fn spacing(&self) -> f64 {
        (self.lx * self.ly * self.lz / self.n as f64).cbrt()
    }

    /// The vertex across face `k` of tetrahedron `t`, in `t`'s frame (`None` only on an inconsistent
    /// complex).
    pub fn opposite(&self, t: usize, k: usize) -> Option<Image> {
        // On a consistent complex the face of `u` towards `t` (the entry naming `t` with the reverse
        // shift) is opposite the vertex across: four comparisons of the adjacency's entries instead of
        // twelve of images (this ran for every exact test of a face).
        let ((u, sh), back) = self.adjacent.with_back_face(t, k);
        if let Some(j) = back {
            let (m, o) = self.tets.get(u as usize, j);
            return Some((m, [o[0] + sh[0], o[1] + sh[1], o[2] + sh[2]]));
        }
        let f = FACE[k];
        let face = [
            self.tets.get(t, f[0]),
            self.tets.get(t, f[1]),
            self.tets.get(t, f[2]),
        ];
        self.tets
            .get_row(u as usize)?
            .iter()
            .map(|&(m, o)| (m, [o[0] + sh[0], o[1] + sh[1], o[2] + sh[2]]))
            .find(|x| !face.contains(x))
    }

    /// The certificate of this triangulation at `reference` (positions in its frame at which it is
    /// Delaunay; not checked here).
    pub fn certificate(&self, reference: Vec<Vec3>) -> Certificate {
        debug_assert_eq!(reference.len(), self.n, "one reference position per node");
        let mut c = Certificate {
            reference,
            top: TOP_SKIN * self.spacing(),
            tol: vec![[Tol::ZERO; 5]; self.tets.len()],
            tmin: vec![Tol::ZERO; self.tets.len()],
            nmin: Vec::new(),
            zero: Vec::new(),
            inc_start: Vec::new(),
            inc: Vec::new(),
            fresh: Vec::new(),
        };
        let all: Vec<u32> = (0..self.tets.len() as u32).collect();
        self.recertify(&mut c, &all);
        c
    }

    /// Renews the certificate `c` of this triangulation at `reference` (positions in its frame at which
    /// it is Delaunay; not checked here), as [`PeriodicDelaunay::certificate`] would make it anew, but
    /// for the predicates whose points the move of the reference displaces by little against their
    /// tolerance: those keep a lowered tolerance instead of being recomputed. A predicate certified
    /// over every placement of its points within `tol` of the old reference `r` (each coordinate) is
    /// certified over every placement within `tol - d` of the new one `r'` when no point of it has
    /// `|r' - r|_inf > d`: that box lies inside the old one. So with `d` the largest displacement of
    /// the reference among the vertices of the predicate's tetrahedra (rounded up), a predicate with
    /// `0 < d <= KEEP_SHARE tol` keeps `min(tol - d, top)` (rounded down); the others (and the
    /// degenerate, `tol = 0`) are computed at `r'` as a new certificate computes them. With a share
    /// of 0.25, on average 42% of the predicates were so kept in the renewals of the fixed migration's
    /// first 8 h, 28% in those of the deformable renewing tissue's first 12 h (BENCHMARKS.md, "Session
    /// 11"); the share is 0.5 since session 17.
    /// Without a certificate of the same tetrahedra and nodes, `c` is made anew.
    pub fn renew(&self, c: &mut Certificate, reference: Vec<Vec3>) {
        let m = self.tets.len();
        if c.tol.len() != m || c.reference.len() != reference.len() || reference.len() != self.n {
            *c = self.certificate(reference);
            return;
        }
        // The reference's move per node, then its largest per tetrahedron.
        let moved: Vec<f64> = reference
            .iter()
            .zip(&c.reference)
            .map(|(&a, &b)| displacement(a, b))
            .collect();
        // Computed where needed rather than listed (a list was 8 bytes per tetrahedron of the renewal's
        // transient, the steps' memory peak).
        let dt = |t: usize| vertex_max(&moved, self.tets.tets(t));
        let top = TOP_SKIN * self.spacing();
        let mut kept = vec![0u8; m];
        for (t, kept_t) in kept.iter_mut().enumerate() {
            let d_t = dt(t);
            for k in 0..5 {
                let d = if k == 4 {
                    d_t
                } else {
                    match self.adjacent.tet(t, k) as usize {
                        u if u < m => d_t.max(dt(u)),
                        _ => f64::INFINITY,
                    }
                };
                let tol = f64::from(c.tol[t][k]);
                if tol > 0.0 && d <= KEEP_SHARE * tol {
                    // `tol - d` rounded down: the difference's rounding is below 1e-15 of it.
                    c.tol[t][k] = Tol::down(((tol - d) * (1.0 - 1e-12)).min(top));
                    *kept_t |= 1 << k;
                }
            }
        }
        c.reference = reference;
        c.top = top;
        self.recertify_tolerances_but(c, Slots::All, Some(&kept), false);
        self.index(c);
    }

    /// Recomputes the tolerances of the tetrahedra `slots` (orientation and all four faces, written on
    /// both sides of each face) at the certificate's reference; resizes the certificate to the current
    /// tetrahedra first.
    pub fn recertify(&self, c: &mut Certificate, slots: &[u32]) {
        self.recertify_tolerances_but(c, Slots::These(slots), None, false);
        self.index(c);
    }

    /// [`PeriodicDelaunay::recertify`] after a repair changed the tetrahedra `slots`: the same
    /// tolerances, and the node minima and incidences updated for them only (while few have changed
    /// since they were last computed in full; see [`Certificate::fresh`]), instead of recomputed over
    /// every tetrahedron. A certificate so updated selects what a fully recomputed one does.
    pub fn recertify_changed(&self, c: &mut Certificate, slots: &[u32]) {
        let touched = self.recertify_tolerances_but(c, Slots::These(slots), None, true);
        let (n, n_t) = (c.reference.len(), self.tets.len());
        let indexed = c.inc_start.len() == n + 1 && c.nmin.len() == n;
        if !indexed || FRESH_SHARE * (c.fresh.len() + slots.len()) > n_t {
            self.index(c);
            return;
        }
        c.fresh.extend_from_slice(slots);
        for t in touched {
            let m = c.tmin[t as usize];
            if m == Tol::ZERO {
                c.zero.push(t);
                continue;
            }
            for i in self.tets.tets(t as usize) {
                if let Some(x) = c.nmin.get_mut(i as usize) {
                    *x = (*x).min(m);
                }
            }
        }
    }

    /// The tolerances of [`PeriodicDelaunay::recertify`]: of the tetrahedra `slots`, but for the
    /// predicates `kept` marks (bit `k` of `kept[t]`: predicate `k` of `t`, faces on both sides), whose
    /// tolerances are left as they are; and `tmin` of the slots and their neighbours, which are
    /// returned (each once, in increasing order) with `list`.
    fn recertify_tolerances_but(
        &self,
        c: &mut Certificate,
        slots: Slots<'_>,
        kept: Option<&[u8]>,
        list: bool,
    ) -> Vec<u32> {
        let count = slots.len(self.tets.len());
        let is_kept = |t: usize, k: usize| kept.is_some_and(|m| m[t] & (1 << k) != 0);
        // Grown with an eighth to spare when the tetrahedra outgrow the room (`resize` alone may double
        // it).
        let n_t = self.tets.len();
        crate::memory::room_for(&mut c.tol, n_t, 8);
        crate::memory::room_for(&mut c.tmin, n_t, 8);
        c.tol.resize(n_t, [Tol::ZERO; 5]);
        c.tmin.resize(n_t, Tol::ZERO);
        let frame = self.frame(std::mem::take(&mut c.reference));
        let top = c.top;
        // A face between two slots is written by the later one (its value overwrites the earlier's):
        // with the slots in increasing order, the earlier one need not compute it.
        let sorted = slots.sorted();
        let written_later = |t: usize, u: u32| sorted && slots.later(t, u);
        // Each face to compute: its five points (from the tetrahedron that owns it), where to write it.
        // Computed `LANES` at a time whenever `JOBS` are waiting (the same values as one by one, and
        // written in the same order as from one list of them all; that list was ~120 bytes per
        // tetrahedron of a whole renewal, the peak of the steps' memory).
        type Job = ([Image; 5], (u32, u8), Option<(u32, u8)>);
        const LANES: usize = 2;
        const JOBS: usize = 4096;
        let write = |c: &mut Certificate, x: Option<(i32, f64)>, at: (u32, u8), back| {
            let x = match x {
                Some((-1, x)) => Tol::down(x),
                _ => Tol::ZERO,
            };
            c.tol[at.0 as usize][at.1 as usize] = x;
            if let Some((u, j)) = back {
                c.tol[u as usize][j as usize] = x;
            }
        };
        // The waiting jobs but the last odd one (all of them with `last`).
        let compute = |c: &mut Certificate, faces: &mut Vec<Job>, last: bool| {
            let even = faces.len() / LANES * LANES;
            for ch in faces[..even].chunks_exact(LANES) {
                let qs: [[Image; 5]; LANES] = std::array::from_fn(|l| ch[l].0);
                let xs = frame.insphere_tolerances(&qs, top);
                for (f, x) in ch.iter().zip(xs) {
                    write(c, x, f.1, f.2);
                }
            }
            if last {
                for f in &faces[even..] {
                    write(c, frame.insphere_tolerance(f.0, top), f.1, f.2);
                }
                faces.clear();
            } else {
                faces.drain(..even);
            }
        };
        let mut faces: Vec<Job> = Vec::with_capacity((4 * count).min(JOBS) + 4);
        for t in (0..count).map(|q| slots.at(q)) {
            if faces.len() >= JOBS {
                compute(c, &mut faces, false);
            }
            let t = t as usize;
            let v = self.tets.row(t);
            // Robust's convention: orient3d(b, a, c, d) > 0 for a positively oriented tetrahedron.
            let rv = [v[1], v[0], v[2], v[3]];
            if !is_kept(t, 4) {
                c.tol[t][4] = match frame.orient3d_tolerance(rv, top) {
                    Some((1, x)) => Tol::down(x),
                    _ => Tol::ZERO,
                };
            }
            for k in 0..4 {
                if written_later(t, self.adjacent.tet(t, k)) || is_kept(t, k) {
                    continue;
                }
                let (u, sh) = self.adjacent.get(t, k);
                let back_shift = [-sh[0], -sh[1], -sh[2]];
                let j = self.adjacent.back_face(u as usize, t as u32, back_shift);
                // Every face from the larger of its two tetrahedra (its five points in that one's
                // order; the rounding of the enclosure depends on it), whichever of them is being
                // recertified: a certificate's tolerances do not depend on the order of its
                // recertifications, and a partial renewal equals a whole one at the same reference.
                let (ot, ok) = match j {
                    Some(j) if (u as usize) > t => (u as usize, j),
                    _ => (t, k),
                };
                let back = j.map(|j| (u, j as u8));
                // The vertex across the face, from the owner: the other one's vertex opposite it, in
                // the owner's frame (`sh` takes `u`'s offsets into `t`'s); searched only on an
                // inconsistent complex.
                let quintuple = match j {
                    Some(j) => {
                        let (far, s) = if ot == t {
                            (self.tets.get(u as usize, j), sh)
                        } else {
                            (self.tets.get(t, k), back_shift)
                        };
                        let v = self.tets.row(ot);
                        let e = (far.0, [far.1[0] + s[0], far.1[1] + s[1], far.1[2] + s[2]]);
                        Some([v[1], v[0], v[2], v[3], e])
                    }
                    None => self.face_quintuple(ot, ok),
                };
                match quintuple {
                    Some(q) => faces.push((q, (t as u32, k as u8), back)),
                    None => {
                        c.tol[t][k] = Tol::ZERO;
                        if let Some((u, j)) = back {
                            c.tol[u as usize][j as usize] = Tol::ZERO;
                        }
                    }
                }
            }
        }
        compute(c, &mut faces, true);
        c.reference = frame.base.into_owned();
        // The slots and their neighbours, each once.
        let n_t = c.tmin.len();
        let with_neighbours = (0..count)
            .flat_map(|q| {
                let t = slots.at(q) as usize;
                self.adjacent
                    .tets(t)
                    .into_iter()
                    .map(|u| u as usize)
                    .chain([t])
            })
            .filter(|&u| u < n_t);
        // Marked when they may be many (not listed first: for a whole renewal that list was 40
        // bytes per tetrahedron), else listed, sorted and deduplicated: the same tetrahedra either
        // way, listed only when asked for (a whole renewal's list was 8 bytes per tetrahedron).
        if 20 * count > n_t {
            let mut mark = vec![false; n_t];
            for t in with_neighbours {
                mark[t] = true;
            }
            let mut touched = Vec::new();
            for t in (0..n_t).filter(|&t| mark[t]) {
                c.tmin[t] = self.tmin_of(c, t);
                if list {
                    touched.push(t as u32);
                }
            }
            touched
        } else {
            let mut touched: Vec<u32> = with_neighbours.map(|t| t as u32).collect();
            touched.sort_unstable();
            touched.dedup();
            for &t in &touched {
                c.tmin[t as usize] = self.tmin_of(c, t as usize);
            }
            touched
        }
    }

    /// Each node's smallest `tmin`, the tetrahedra of `tmin = 0`, and each node's tetrahedra (a
    /// counting sort of the vertex slots), computed in full.
    fn index(&self, c: &mut Certificate) {
        c.fresh.clear();
        let n = c.reference.len();
        c.nmin.clear();
        c.nmin.resize(n, Tol::INFINITY);
        c.inc_start.clear();
        c.inc_start.resize(n + 1, 0);
        c.zero.clear();
        for (t, (v, &m)) in self.tets.nodes().zip(&c.tmin).enumerate() {
            if m == Tol::ZERO {
                c.zero.push(t as u32);
            }
            for i in v {
                let i = i as usize;
                if i < n {
                    if m > Tol::ZERO {
                        c.nmin[i] = c.nmin[i].min(m);
                    }
                    c.inc_start[i + 1] += 1;
                }
            }
        }
        for i in 0..n {
            c.inc_start[i + 1] += c.inc_start[i];
        }
        c.inc.clear();
        c.inc.resize(c.inc_start[n] as usize, 0);
        let mut next = c.inc_start.clone();
        for (t, v) in self.tets.nodes().enumerate() {
            for i in v {
                let i = i as usize;
                if i < n {
                    c.inc[next[i] as usize] = t as u32;
                    next[i] += 1;
                }
            }
        }
    }

    /// Moves the reference of the nodes `nodes` to `at(i)` and recertifies their tetrahedra (every
    /// predicate with one of them among its points is a predicate of one of their tetrahedra: the
    /// orientations and faces of those tetrahedra, a face from the side where the node is a vertex).
    /// The others keep their reference and tolerances. A tolerance is a statement about the
    /// reference positions of its own points only, so a certificate whose nodes have references from
    /// different times is as sound as one renewed at once. Returns the tetrahedra recertified, or
    /// `None` (nothing changed) when the certificate's incidence is not that of this triangulation.
    pub fn rereference(
        &self,
        c: &mut Certificate,
        nodes: &[u32],
        at: impl Fn(usize) -> Vec3,
    ) -> Option<usize> {
        let n = c.reference.len();
        if c.inc_start.len() != n + 1 || c.tol.len() != self.tets.len() || n != self.n {
            return None;
        }
        let mut slots: Vec<u32> = Vec::new();
        for &i in nodes {
            let i = i as usize;
            if i >= n {
                return None;
            }
            slots.extend_from_slice(&c.inc[c.inc_start[i] as usize..c.inc_start[i + 1] as usize]);
        }
        // The tetrahedra changed since the incidences were computed: those with one of the nodes.
        let n_t = self.tets.len() as u32;
        if !c.fresh.is_empty() {
            let mut is_node = vec![false; n];
            for &i in nodes {
                is_node[i as usize] = true;
            }
            slots.extend(c.fresh.iter().copied().filter(|&t| {
                t < n_t
                    && self
                        .tets
                        .row(t as usize)
                        .iter()
                        .any(|&(i, _)| is_node.get(i as usize) == Some(&true))
            }));
        }
        slots.retain(|&t| t < n_t);
        for &i in nodes {
            c.reference[i as usize] = at(i as usize);
        }
        slots.sort_unstable();
        slots.dedup();
        self.recertify(c, &slots);
        Some(slots.len())
    }

    /// The five points of the in-sphere test of face `k` of `t` (`t` positively oriented in robust's
    /// order, then the vertex across the face), or `None` on an inconsistent complex.
    fn face_quintuple(&self, t: usize, k: usize) -> Option<[Image; 5]> {
        let v = self.tets.row(t);
        let e = self.opposite(t, k)?;
        Some([v[1], v[0], v[2], v[3], e])
    }

    /// The smallest tolerance of tetrahedron `t`'s orientation and faces, each face's from both sides
    /// (the same on a consistent complex).
    fn tmin_of(&self, c: &Certificate, t: usize) -> Tol {
        let mut m = c.tol[t].iter().fold(Tol(0x7f80), |m, &x| m.min(x));
        for k in 0..4 {
            let (u, sh) = self.adjacent.get(t, k);
            match self
                .adjacent
                .back_face(u as usize, t as u32, [-sh[0], -sh[1], -sh[2]])
            {
                Some(j) => m = m.min(c.tol[u as usize][j]),
                None => m = Tol::ZERO,
            }
        }
        m
    }
}
