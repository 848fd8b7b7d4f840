//! Periodic 3D Delaunay triangulation of the cell centres: build, query, validate.
//!
//! The domain is periodic in x and y (`lx`, `ly`). For connectivity only, the slab is closed into a
//! 3-torus: with the points' z range `[zmin, zmax]`, the z period is `lz = (zmax - zmin) + gap`
//! (`gap > 0`, default 3). The triangulation is then a true periodic triangulation of
//! `lx x ly x lz`: every tetrahedron is finite, there is no hull. Tetrahedra that cross the empty gap
//! join the top layer to the bottom one (their edges have a non-zero z offset, [`Edge::crosses_gap`],
//! and are longer than the gap at build, than half the gap after `update`s); the physics ignores them
//! through its cutoff. `lz` is fixed when the triangulation is built.
//!
//! A vertex of the covering space is an [`Image`] `(node, [ox, oy, oz])`: the point
//! `p[node] + (ox lx, oy ly, oz lz)`. Every predicate is exact on such points (see `predicates`), ties
//! are broken by a symbolic perturbation keyed on the node index (then the offset, for two images of
//! one node, which only a box too small for the tie-break can need: rejected), so the result is
//! unique, exactly periodic and exactly translation invariant, including on the degenerate lattice.
//!
//! Construction (`build.rs`): Bowyer–Watson over the points and their images within a margin of the
//! fundamental cell, in Hilbert order, inside a super-tetrahedron; the tetrahedra whose circumcentre
//! lies in the fundamental cell are extracted, normalised and deduplicated, and each is certified (its
//! circumsphere lies inside the region where the cloud equals the infinite periodic set, so it is
//! Delaunay for the infinite set); otherwise the margin grows and the cloud is rebuilt. Completeness is
//! certified exactly: every face must be shared by exactly two extracted tetrahedra.
//!
//! Maintenance (`update.rs`): `update` renames offsets for nodes that wrapped, checks every face's
//! local Delaunay condition exactly, repairs by 2-3 / 3-2 flips (4-4 where two apexes and an edge of
//! the face are exactly coplanar), and rebuilds when a tetrahedron
//! inverted or a face cannot be flipped. `insert` / `remove` rebuild; `insert_node` / `remove_node`
//! (`incremental.rs`, what the connectivity uses for divisions and deaths) change the star locally. `validate` (`validate.rs`)
//! re-checks everything exactly, for tests.
//!
//! Files: `expansion.rs` (Shewchuk's exact arithmetic), `predicates.rs` (exact periodic orient3d /
//! insphere and the symbolic perturbation), `bowyer_watson.rs` (the cloud triangulation), `build.rs`,
//! `update.rs`, `validate.rs`, `grid.rs` (points near a sphere), `fxhash.rs` (a fast hasher).
//!
//! The module knows nothing about cells or kinds.

pub mod adjacency;
mod bowyer_watson;
mod build;
pub mod certificate;
pub mod expansion;
mod fxhash;
mod grid;
mod incremental;
pub mod predicates;
mod repair;
mod update;
mod validate;

#[cfg(test)]
mod tests;

use crate::geometry::{PeriodicBox, PeriodicEdge, PeriodicTriangle, Vec3};
pub use certificate::{Certificate, Scan, Tol};
pub use incremental::Refused;
pub use predicates::Image;
pub(crate) use repair::merge_into_by;
pub use repair::Repair;
use std::fmt;
pub use update::{RebuildReason, UpdateOutcome};

/// The shear of the 3-torus closure, as fractions of `lx` and `ly`: one z period also translates by
/// `(SHEAR[0] lx, SHEAR[1] ly)`. Without it the top and bottom layers of the lattice with an odd number
/// of layers are exact translates of each other across the gap, and the tetrahedra there carry exact
/// ties and coplanarities that no 2-3 / 3-2 flip can resolve as the layers move. (Irrational-looking
/// fractions, `2 - golden ratio` and `sqrt(5) - 2`, so no lattice direction lines up.)
pub(crate) const SHEAR: [f64; 2] = [0.381_966_011_250_105_1, 0.236_067_977_499_789_7];

/// The shear vector of a box.
pub fn shear_of(lx: f64, ly: f64) -> [f64; 2] {
    [SHEAR[0] * lx, SHEAR[1] * ly]
}

/// Integer image offset along x, y and z (z in units of the connectivity period `lz`), a byte each as
/// in [`Image`].
pub type Offset = [i8; 3];

/// Build options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Empty gap added to the z range to make the z period: `lz = (zmax - zmin) + gap`. Must be > 0.
    pub gap: f64,
    /// An explicit z period (used when it exceeds the z range; the effective gap is then
    /// `lz - (zmax - zmin)`): restoring a checkpoint rebuilds the very same 3-torus.
    pub lz: Option<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options { gap: 3.0, lz: None }
    }
}

/// An edge from node `i` to the image `r_j + shift . (lx, ly, lz)` of node `j`.
/// Canonical form: `i < j`, or `i == j` with `shift` lexicographically positive.
/// A non-zero `shift[2]` means the edge crosses the z gap (top layer to bottom layer).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Edge {
    pub i: u32,
    pub j: u32,
    pub shift: Offset,
}

impl Edge {
    /// Whether the edge crosses the empty z gap of the 3-torus closure.
    #[inline]
    pub fn crosses_gap(&self) -> bool {
        self.shift[2] != 0
    }

    /// The engine's xy-periodic edge, or `None` for an edge that crosses the z gap.
    #[inline]
    pub fn periodic_edge(&self) -> Option<PeriodicEdge> {
        (!self.crosses_gap()).then_some(PeriodicEdge {
            i: self.i,
            j: self.j,
            shift: [i32::from(self.shift[0]), i32::from(self.shift[1])],
        })
    }

    /// The canonical edge between two images.
    pub fn between(a: Image, b: Image) -> Edge {
        let d = |p: Offset, q: Offset| [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
        if a.0 < b.0 {
            Edge {
                i: a.0,
                j: b.0,
                shift: d(a.1, b.1),
            }
        } else if a.0 > b.0 {
            Edge {
                i: b.0,
                j: a.0,
                shift: d(b.1, a.1),
            }
        } else {
            let s = d(a.1, b.1);
            let s = if s < [0, 0, 0] {
                [-s[0], -s[1], -s[2]]
            } else {
                s
            };
            Edge {
                i: a.0,
                j: a.0,
                shift: s,
            }
        }
    }
}

/// One face of one tetrahedron, seen from that tetrahedron (each triangle of the triangulation appears
/// twice, once from each side). All images are in the tetrahedron's frame. `vertices` are ordered so
/// that `(v1 - v0) x (v2 - v0)` points towards `opposite`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TetFace {
    pub tet: usize,
    /// Index (0..4) in the tetrahedron of the vertex opposite the face.
    pub face: usize,
    pub vertices: [Image; 3],
    pub opposite: Image,
}

impl TetFace {
    /// The face as the engine's xy-periodic triangle: rotated (orientation kept) so that the vertex
    /// of smallest (node, offset) comes first, translated so that its shift is `[0, 0]`. `None` when
    /// the face crosses the z gap (its vertices have different z offsets). The two sides of one
    /// triangle give the same first vertex and the other two swapped, so sorting `v[1..]` (with
    /// their shifts) identifies them.
    pub fn triangle(&self) -> Option<PeriodicTriangle> {
        let v = self.vertices;
        if v[1].1[2] != v[0].1[2] || v[2].1[2] != v[0].1[2] {
            return None;
        }
        let first = (0..3)
            .min_by(|&a, &b| predicates::key_cmp(v[a], v[b]))
            .unwrap_or(0);
        let r = [v[first], v[(first + 1) % 3], v[(first + 2) % 3]];
        let o = r[0].1;
        Some(PeriodicTriangle {
            v: r.map(|x| x.0),
            shift: r.map(|x| [0, 1].map(|k| i32::from(x.1[k]) - i32::from(o[k]))),
        })
    }
}

/// Local indices of the face opposite vertex `k`, ordered so that the face normal points at `k`
/// (an even permutation of the tetrahedron with `k` last).
pub(crate) const FACE: [[usize; 3]; 4] = [[1, 3, 2], [0, 2, 3], [0, 3, 1], [0, 1, 2]];

/// Why a triangulation could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum DelaunayError {
    /// `lx` or `ly` not finite and positive, or outside `[2^-150, 1e50]` (see `OutOfRange`).
    InvalidBox { lx: f64, ly: f64 },
    /// `gap` not finite and positive, or outside `[2^-150, 1e50]`.
    InvalidGap { gap: f64 },
    /// Fewer than 4 points.
    TooFewPoints { n: usize },
    /// A coordinate is NaN or infinite.
    NonFinite { index: usize, point: Vec3 },
    /// A point outside `[0, lx) x [0, ly)`.
    OutsideBox {
        index: usize,
        point: Vec3,
        lx: f64,
        ly: f64,
    },
    /// A coordinate outside the range where the exact predicates are exact: each must be 0 or have
    /// `2^-150 <= |c| <= 1e50` (beyond, expansion arithmetic could overflow or underflow).
    OutOfRange { index: usize, point: Vec3 },
    /// Two points at the same position.
    Coincident {
        first: usize,
        second: usize,
        point: Vec3,
    },
    /// All points on one plane (or line).
    Coplanar { n: usize },
    /// The box is so small relative to the point spacing that an exactly cospherical set of five or more
    /// points (a tie) holds two images of one node, so the tie-break keyed on the node index alone is
    /// not defined there. `diameter` is that sphere's diameter. (Two images of one node in one
    /// tetrahedron without a tie are allowed: that is a node joined to its own image, `i == j`.)
    BoxTooSmall {
        node: u32,
        diameter: f64,
        min_period: f64,
    },
    /// `update` was given a different number of points than the triangulation has nodes.
    WrongCount { expected: usize, got: usize },
    /// `remove` was given a node index out of range.
    NoSuchNode { node: u32, n: usize },
    /// The construction could not be certified (should not happen on valid input).
    Failed { reason: String },
}

impl fmt::Display for DelaunayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use DelaunayError::*;
        match self {
            InvalidBox { lx, ly } => write!(f, "invalid periodic box: lx = {lx}, ly = {ly} (both must be in [2^-150, 1e50])"),
            InvalidGap { gap } => write!(f, "invalid z gap {gap} (must be in [2^-150, 1e50])"),
            TooFewPoints { n } => write!(f, "a 3D triangulation needs at least 4 points, got {n}"),
            NonFinite { index, point } => write!(f, "point {index} has a non-finite coordinate: {point:?}"),
            OutsideBox { index, point, lx, ly } => {
                write!(f, "point {index} at {point:?} lies outside the box [0, {lx}) x [0, {ly})")
            }
            OutOfRange { index, point } => write!(
                f,
                "point {index} at {point:?} has a coordinate outside the exactly supported range \
                 (0, or 2^-150 <= |c| <= 1e50)"
            ),
            Coincident { first, second, point } => {
                write!(f, "points {first} and {second} coincide at {point:?}")
            }
            Coplanar { n } => write!(f, "all {n} points lie on one plane"),
            BoxTooSmall { node, diameter, min_period } => write!(
                f,
                "box too small: an exactly cospherical set on a sphere of diameter {diameter} holds two images \
                 of node {node} (smallest period {min_period}); the node-keyed tie-break is undefined there"
            ),
            NoSuchNode { node, n } => write!(f, "no node {node}: the triangulation has {n} nodes"),
            WrongCount { expected, got } => {
                write!(f, "update given {got} points, the triangulation has {expected} nodes")
            }
            Failed { reason } => write!(f, "triangulation failed: {reason}"),
        }
    }
}

impl std::error::Error for DelaunayError {}

/// The periodic Delaunay triangulation of `n` nodes on the 3-torus `lx x ly x lz`.
#[derive(Clone, Debug)]
pub struct PeriodicDelaunay {
    pub(crate) n: usize,
    pub(crate) lx: f64,
    pub(crate) ly: f64,
    pub(crate) lz: f64,
    pub(crate) zmin: f64,
    pub(crate) gap: f64,
    /// The node positions the triangulation is Delaunay for (the last build or update).
    pub(crate) positions: Vec<Vec3>,
    /// The x and y displacement of one z period ([`shear_of`]).
    pub(crate) shear: [f64; 2],
    /// Positively oriented (`det[b-a, c-a, d-a] > 0`), the smallest image first-offset normalised.
    pub(crate) tets: adjacency::Quads,
    /// `adjacent[t][k] = (u, shift)`: the tetrahedron across the face opposite vertex `k` of `t`; adding
    /// `shift` to the offsets of `u` puts it in the frame of `t`.
    pub(crate) adjacent: adjacency::Adjacency,
    pub(crate) edges: Vec<Edge>,
    /// CSR neighbour lists, made from `edges` on first use (only tests and diagnostics read them).
    pub(crate) nbr: std::sync::OnceLock<(Vec<u32>, Vec<Image>)>,
    /// Margin (x, y, z) of the image cloud of the last build, and how many cloud builds it took.
    pub(crate) margin: [f64; 3],
    pub(crate) rounds: usize,
}

impl PeriodicDelaunay {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("positions", &self.positions);
        p.within("tets", |p| self.tets.heap(p));
        p.within("adjacent", |p| self.adjacent.heap(p));
        p.vec("edges", &self.edges);
        if let Some((a, b)) = self.nbr.get() {
            p.vec("nbr_start", a);
            p.vec("nbr", b);
        }
    }

    /// Builds the triangulation of `points` (wrapped into the box) with the default gap 3.
    pub fn build(points: &[Vec3], pbox: PeriodicBox) -> Result<Self, DelaunayError> {
        build::build(points, pbox, &Options::default())
    }

    /// Builds the triangulation with explicit options.
    pub fn build_with(
        points: &[Vec3],
        pbox: PeriodicBox,
        options: &Options,
    ) -> Result<Self, DelaunayError> {
        build::build(points, pbox, options)
    }

    /// Number of nodes.
    pub fn num_nodes(&self) -> usize {
        self.n
    }
    /// The xy box.
    pub fn periodic_box(&self) -> PeriodicBox {
        PeriodicBox::new(self.lx, self.ly)
    }
    /// The frame of the predicates for positions `base` (this triangulation's periods and shear):
    /// owned from a `Vec`, borrowed from a slice.
    pub fn frame<'a>(
        &self,
        base: impl Into<std::borrow::Cow<'a, [Vec3]>>,
    ) -> predicates::Frame<'a> {
        predicates::Frame {
            base: base.into(),
            len: [self.lx, self.ly, self.lz],
            shear: self.shear,
        }
    }

    /// The xy displacement of one z period (see [`SHEAR`]).
    pub fn shear(&self) -> [f64; 2] {
        self.shear
    }

    /// The z period of the 3-torus closure, fixed at build.
    pub fn lz(&self) -> f64 {
        self.lz
    }
    /// The smallest z of the points at build.
    pub fn zmin(&self) -> f64 {
        self.zmin
    }
    /// The gap the z period was built with.
    pub fn gap(&self) -> f64 {
        self.gap
    }
    /// Image-cloud margin along x, y, z used by the last (certified) cloud build, and the number of
    /// cloud builds it took.
    pub fn margin(&self) -> ([f64; 3], usize) {
        (self.margin, self.rounds)
    }

    /// Tetrahedra, each four images with positive orientation `det[b-a, c-a, d-a] > 0` (equivalently
    /// `robust::orient3d(a, b, c, d) < 0`), in the frame where the vertex of smallest (node, offset)
    /// has offset zero. Each periodic tetrahedron appears once.
    pub fn tetrahedra(&self) -> &adjacency::Quads {
        &self.tets
    }

    /// Neighbour of tetrahedron `t` across the face opposite its vertex `k`, with the shift that takes
    /// that tetrahedron's offsets into `t`'s frame.
    pub fn adjacent(&self, t: usize, k: usize) -> (usize, Offset) {
        let (u, s) = self.adjacent.get(t, k);
        (u as usize, s)
    }

    /// Every edge of the triangulation, canonical, sorted. Edges with `shift[2] != 0` cross the z gap.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// The edges that do not cross the z gap, as the engine's xy-periodic edges (sorted).
    pub fn periodic_edges(&self) -> Vec<PeriodicEdge> {
        // Counted first: collected from the filter, the list would keep up to twice its length as
        // capacity (at 10^5 nodes 169 bytes per node instead of 99).
        let m = self.edges.iter().filter(|e| !e.crosses_gap()).count();
        let mut out = Vec::with_capacity(m);
        out.extend(self.edges.iter().filter_map(|e| e.periodic_edge()));
        out
    }

    /// The edges that cross the z gap (top layer to bottom layer through the 3-torus closure).
    pub fn gap_edges(&self) -> impl Iterator<Item = &Edge> + '_ {
        self.edges.iter().filter(|e| e.crosses_gap())
    }

    /// Neighbour lists in CSR form: the neighbours of node `i` are `list[start[i]..start[i + 1]]`, each
    /// an image `(j, offset)` relative to node `i` at offset zero (gap-crossing ones included: their
    /// `offset[2] != 0`).
    pub fn neighbour_csr(&self) -> (&[u32], &[Image]) {
        let (start, list) = self.csr();
        (start, list)
    }

    /// The neighbours of node `i` (see [`Self::neighbour_csr`]).
    pub fn neighbours(&self, i: usize) -> &[Image] {
        let (start, list) = self.csr();
        &list[start[i] as usize..start[i + 1] as usize]
    }

    fn csr(&self) -> &(Vec<u32>, Vec<Image>) {
        self.nbr
            .get_or_init(|| build::neighbours_from_edges(self.n, &self.edges))
    }

    /// Forgets the neighbour lists after the edges changed.
    pub(crate) fn invalidate_neighbours(&mut self) {
        self.nbr = std::sync::OnceLock::new();
    }

    /// Every (tetrahedron, face) pair with the opposite vertex; each triangle appears twice.
    pub fn faces(&self) -> impl Iterator<Item = TetFace> + '_ {
        self.tets.rows().enumerate().flat_map(|(t, v)| {
            (0..4).map(move |k| TetFace {
                tet: t,
                face: k,
                vertices: FACE[k].map(|m| v[m]),
                opposite: v[k],
            })
        })
    }

    /// Checks, with exact predicates, that the triangulation is a valid periodic triangulation of the
    /// 3-torus and Delaunay for `points` (perturbed sense). See `validate.rs`.
    pub fn validate(&self, points: &[Vec3]) -> Result<(), String> {
        validate::validate(self, points)
    }

    /// The part of [`PeriodicDelaunay::validate`] that needs no positions: every face shared by exactly
    /// two tetrahedra, and the stored adjacency (what walks, flips, certificates and the incremental
    /// operations read) the one the faces define.
    pub fn validate_adjacency(&self) -> Result<(), String> {
        validate::stored_adjacency_matches(self).map(|_| ())
    }
}

impl PeriodicDelaunay {
    /// Renumbers the tetrahedra in spatial order: by the Morton (Z-order) key of the cell of their first
    /// vertex's position on a grid of the mean point spacing (x and y wrapped into the box, z from the
    /// lowest node), ties by the old index. Tetrahedra that share a face then mostly sit near each other
    /// in memory, so the walks over a face's neighbour (the checks, the certificate, the repairs) stay in
    /// cache on large triangulations; a fresh build leaves them in the order of the cloud
    /// triangulation's slots (on 10^5 random-perturbed lattice nodes, half of the neighbours 3,000 or
    /// more tetrahedra away, a tenth 96,000). The triangulation is the same: every tetrahedron with its
    /// vertices in their order and offsets, the adjacency renumbered with it. Returns the new index of
    /// every old one (for whatever else holds tetrahedron indices).
    pub(crate) fn order_spatially(&mut self) -> Vec<u32> {
        let m = self.tets.len();
        let cell = (self.lx * self.ly * self.lz / self.n.max(1) as f64).cbrt();
        let zlow = self
            .positions
            .iter()
            .fold(f64::INFINITY, |a, p| a.min(p[2]));
        const CELLS: f64 = (1u64 << 21) as f64 - 1.0;
        let coordinate = |x: f64| (x / cell).clamp(0.0, CELLS) as u64;
        // The 21 low bits of x, two zeros after each.
        let spread = |x: u64| {
            let mut x = x & 0x1f_ffff;
            x = (x | x << 32) & 0x001f_0000_0000_ffff;
            x = (x | x << 16) & 0x001f_0000_ff00_00ff;
            x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
            x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
            (x | x << 2) & 0x1249_2492_4924_9249
        };
        let key = |t: &[Image; 4]| -> u64 {
            let p = self.positions[t[0].0 as usize];
            spread(coordinate(p[0].rem_euclid(self.lx)))
                | spread(coordinate(p[1].rem_euclid(self.ly))) << 1
                | spread(coordinate(p[2] - zlow)) << 2
        };
        let mut order: Vec<(u64, u32)> = self
            .tets
            .iter()
            .enumerate()
            .map(|(t, v)| (key(&v), t as u32))
            .collect();
        order.sort_unstable();
        let mut new_of = vec![0u32; m];
        for (new, &(_, old)) in order.iter().enumerate() {
            new_of[old as usize] = new as u32;
        }
        self.tets = order
            .iter()
            .map(|&(_, t)| self.tets.row(t as usize))
            .collect();
        self.adjacent = adjacency::Adjacency::from_rows(order.iter().map(|&(_, t)| {
            self.adjacent
                .row(t as usize)
                .map(|(u, s)| (new_of[u as usize], s))
        }));
        new_of
    }
}
