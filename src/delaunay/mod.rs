//! Periodic 3D Delaunay triangulation of the cell centres: build, query, validate.
//!
//! The domain is periodic in x and y (`lx`, `ly`). For connectivity only, the slab is closed into a
//! 3-torus: with the points' z range `[zmin, zmax]`, the z period is `lz = (zmax - zmin) + gap`
//! (`gap > 0`, default 3). The triangulation is then a true periodic triangulation of
//! `lx x ly x lz`: every tetrahedron is finite, there is no hull. Tetrahedra that cross the empty gap
//! join the top layer to the bottom one (their edges have a non-zero z offset and are longer than the
//! gap); the physics ignores them through its cutoff. `lz` is fixed when the triangulation is built.
//!
//! A vertex of the covering space is an [`Image`] `(node, [ox, oy, oz])`: the point
//! `p[node] + (ox lx, oy ly, oz lz)`. Every predicate is exact on such points (see `predicates`), ties
//! are broken by a symbolic perturbation keyed on the node index, so the result is unique, exactly
//! periodic and exactly translation invariant, including on the degenerate lattice.
//!
//! Construction (`build.rs`): Bowyer–Watson over the points and their images within a margin of the
//! fundamental cell, in Hilbert order, inside a super-tetrahedron; the tetrahedra whose circumcentre
//! lies in the fundamental cell are extracted, normalised and deduplicated, and each is certified (its
//! circumsphere lies inside the region where the cloud equals the infinite periodic set, so it is
//! Delaunay for the infinite set); otherwise the margin grows and the cloud is rebuilt. Completeness is
//! certified exactly: every face must be shared by exactly two extracted tetrahedra.
//!
//! The module knows nothing about cells or kinds.

mod bowyer_watson;
mod build;
pub mod expansion;
pub mod predicates;
mod validate;

#[cfg(test)]
mod tests;

use crate::geometry::{PeriodicBox, PeriodicEdge, Vec3};
pub use predicates::Image;
use std::fmt;

/// Integer image offset along x, y and z (z in units of the connectivity period `lz`).
pub type Offset = [i32; 3];

/// Build options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Empty gap added to the z range to make the z period: `lz = (zmax - zmin) + gap`. Must be > 0.
    pub gap: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options { gap: 3.0 }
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
            shift: [self.shift[0], self.shift[1]],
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

/// Local indices of the face opposite vertex `k`, ordered so that the face normal points at `k`
/// (an even permutation of the tetrahedron with `k` last).
pub const FACE: [[usize; 3]; 4] = [[1, 3, 2], [0, 2, 3], [0, 3, 1], [0, 1, 2]];

/// Why a triangulation could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum DelaunayError {
    /// `lx` or `ly` not finite and positive.
    InvalidBox { lx: f64, ly: f64 },
    /// `gap` not finite and positive.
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
    /// Two points at the same position.
    Coincident {
        first: usize,
        second: usize,
        point: Vec3,
    },
    /// All points on one plane (or line).
    Coplanar { n: usize },
    /// A circumsphere of the triangulation is so large relative to the box that two images of one node
    /// would meet in one predicate (or one tetrahedron holds two images of one node): the tie-break
    /// keyed on the node index would not be well defined. `diameter` is that sphere's diameter.
    BoxTooSmall {
        node: u32,
        diameter: f64,
        min_period: f64,
    },
    /// The construction could not be certified (should not happen on valid input).
    Failed { reason: String },
}

impl fmt::Display for DelaunayError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use DelaunayError::*;
        match self {
            InvalidBox { lx, ly } => write!(f, "invalid periodic box: lx = {lx}, ly = {ly} (both must be finite and > 0)"),
            InvalidGap { gap } => write!(f, "invalid z gap {gap} (must be finite and > 0)"),
            TooFewPoints { n } => write!(f, "a 3D triangulation needs at least 4 points, got {n}"),
            NonFinite { index, point } => write!(f, "point {index} has a non-finite coordinate: {point:?}"),
            OutsideBox { index, point, lx, ly } => {
                write!(f, "point {index} at {point:?} lies outside the box [0, {lx}) x [0, {ly})")
            }
            Coincident { first, second, point } => {
                write!(f, "points {first} and {second} coincide at {point:?}")
            }
            Coplanar { n } => write!(f, "all {n} points lie on one plane"),
            BoxTooSmall { node, diameter, min_period } => write!(
                f,
                "box too small: a circumsphere of diameter {diameter} through node {node} is not smaller than \
                 the smallest period {min_period}, so two images of one node meet in one predicate"
            ),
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
    /// Positively oriented (`det[b-a, c-a, d-a] > 0`), the smallest image first-offset normalised.
    pub(crate) tets: Vec<[Image; 4]>,
    /// `adjacent[t][k] = (u, shift)`: the tetrahedron across the face opposite vertex `k` of `t`; adding
    /// `shift` to the offsets of `u` puts it in the frame of `t`.
    pub(crate) adjacent: Vec<[(u32, Offset); 4]>,
    pub(crate) edges: Vec<Edge>,
    pub(crate) nbr_start: Vec<u32>,
    pub(crate) nbr: Vec<Image>,
    /// Margin (x, y, z) of the image cloud of the last build, and how many cloud builds it took.
    pub(crate) margin: [f64; 3],
    pub(crate) rounds: usize,
}

impl PeriodicDelaunay {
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
    pub fn tetrahedra(&self) -> &[[Image; 4]] {
        &self.tets
    }

    /// Neighbour of tetrahedron `t` across the face opposite its vertex `k`, with the shift that takes
    /// that tetrahedron's offsets into `t`'s frame.
    pub fn adjacent(&self, t: usize, k: usize) -> (usize, Offset) {
        let (u, s) = self.adjacent[t][k];
        (u as usize, s)
    }

    /// Every edge of the triangulation, canonical, sorted. Edges with `shift[2] != 0` cross the z gap.
    pub fn edges(&self) -> &[Edge] {
        &self.edges
    }

    /// The edges that do not cross the z gap, as the engine's xy-periodic edges (sorted).
    pub fn periodic_edges(&self) -> Vec<PeriodicEdge> {
        self.edges
            .iter()
            .filter_map(|e| e.periodic_edge())
            .collect()
    }

    /// The edges that cross the z gap (top layer to bottom layer through the 3-torus closure).
    pub fn gap_edges(&self) -> impl Iterator<Item = &Edge> + '_ {
        self.edges.iter().filter(|e| e.crosses_gap())
    }

    /// Neighbour lists in CSR form: the neighbours of node `i` are `list[start[i]..start[i + 1]]`, each
    /// an image `(j, offset)` relative to node `i` at offset zero (gap-crossing ones included: their
    /// `offset[2] != 0`).
    pub fn neighbour_csr(&self) -> (&[u32], &[Image]) {
        (&self.nbr_start, &self.nbr)
    }

    /// The neighbours of node `i` (see [`Self::neighbour_csr`]).
    pub fn neighbours(&self, i: usize) -> &[Image] {
        &self.nbr[self.nbr_start[i] as usize..self.nbr_start[i + 1] as usize]
    }

    /// Every (tetrahedron, face) pair with the opposite vertex; each triangle appears twice.
    pub fn faces(&self) -> impl Iterator<Item = TetFace> + '_ {
        self.tets.iter().enumerate().flat_map(|(t, v)| {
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
}
