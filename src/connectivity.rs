//! Tissue-level connectivity: the periodic Delaunay triangulation of all nodes (cells and ghosts), and
//! what the physics reads from it — the xy-periodic edges and the epithelial surface `S^E`.
//!
//! `S^E` (MODEL.md): the triangles of the tetrahedralisation whose three vertices are epithelial and which
//! are a face of at least one tetrahedron whose fourth vertex is stromal, each triangle once.
//!
//! The triangulation is built on positions wrapped into the box; the tissue's stored positions may lie
//! outside it (`epi_tissue_set_positions` does not wrap). Every edge and triangle here is expressed in the
//! frame of the *stored* positions: if node `k` is stored at `wrapped_k + s_k . L`, an edge `(i, j, shift)`
//! of the wrapped triangulation becomes `(i, j, shift - s_j + s_i)`. Energies are then smooth functions of
//! the stored positions for as long as the connectivity is kept.

use crate::delaunay::{DelaunayError, Image, Options, PeriodicDelaunay};
use crate::error::{Error, Result};
use crate::geometry::{PeriodicBox, PeriodicEdge, PeriodicTriangle, Shift, Vec3};
use crate::tissue::Kind;

/// The connectivity of a tissue at the positions it was built from.
#[derive(Clone, Debug)]
pub struct Connectivity {
    tri: PeriodicDelaunay,
    /// `s_k`: stored position of node `k` = wrapped position + `s_k . L`.
    wrap_shift: Vec<Shift>,
    edges: Vec<PeriodicEdge>,
    surface: Vec<PeriodicTriangle>,
}

/// Maps a triangulation error to the engine's error, keeping its message.
fn geometry_error(e: DelaunayError) -> Error {
    match e {
        DelaunayError::NonFinite { .. }
        | DelaunayError::InvalidBox { .. }
        | DelaunayError::InvalidGap { .. } => Error::invalid(e.to_string()),
        _ => Error::Geometry(e.to_string()),
    }
}

impl Connectivity {
    /// Triangulates `pos` (any frame: wrapped internally) and extracts the edges and `S^E`.
    pub fn build(
        pos: &[Vec3],
        kinds: &[Kind],
        bbox: PeriodicBox,
        z_gap: f64,
    ) -> Result<Connectivity> {
        if pos.len() != kinds.len() {
            return Err(Error::invalid(format!(
                "{} positions for {} kinds",
                pos.len(),
                kinds.len()
            )));
        }
        let mut wrapped = Vec::with_capacity(pos.len());
        let mut wrap_shift = Vec::with_capacity(pos.len());
        for p in pos {
            let (w, s) = bbox.wrap(*p);
            wrapped.push(w);
            wrap_shift.push(s);
        }
        let tri = PeriodicDelaunay::build_with(&wrapped, bbox, &Options { gap: z_gap })
            .map_err(geometry_error)?;
        let edges = tri
            .periodic_edges()
            .into_iter()
            .map(|e| {
                let (si, sj) = (wrap_shift[e.i as usize], wrap_shift[e.j as usize]);
                PeriodicEdge {
                    i: e.i,
                    j: e.j,
                    shift: [e.shift[0] - sj[0] + si[0], e.shift[1] - sj[1] + si[1]],
                }
            })
            .collect();
        let surface = epithelial_surface(&tri, kinds)
            .into_iter()
            .map(|t| {
                let mut shift = [[0; 2]; 3];
                for k in 0..3 {
                    let s = wrap_shift[t.v[k] as usize];
                    shift[k] = [t.shift[k][0] - s[0], t.shift[k][1] - s[1]];
                }
                let base = shift[0];
                for s in shift.iter_mut() {
                    *s = [s[0] - base[0], s[1] - base[1]];
                }
                PeriodicTriangle { v: t.v, shift }
            })
            .collect();
        Ok(Connectivity {
            tri,
            wrap_shift,
            edges,
            surface,
        })
    }

    /// The triangulation (of the wrapped positions).
    pub fn triangulation(&self) -> &PeriodicDelaunay {
        &self.tri
    }

    /// Every edge that does not cross the z gap, canonical, in the stored-position frame.
    pub fn edges(&self) -> &[PeriodicEdge] {
        &self.edges
    }

    /// The epithelial surface `S^E`, each triangle once, oriented with its normal
    /// `(v1 - v0) x (v2 - v0)` pointing away from the stromal side, in the stored-position frame.
    pub fn surface(&self) -> &[PeriodicTriangle] {
        &self.surface
    }

    /// Shift of each stored position relative to the wrapped position the triangulation used.
    pub fn wrap_shifts(&self) -> &[Shift] {
        &self.wrap_shift
    }
}

/// `S^E` of a triangulation, in the triangulation's (wrapped) frame: faces with three epithelial vertices
/// and a stromal opposite vertex, deduplicated (a triangle with stromal tetrahedra on both sides is listed
/// once), oriented away from the first stromal tetrahedron found. Faces across the z gap are never part of
/// it (the ghost layers keep the epithelium away from the gap; such a face would join the sheet's top and
/// bottom through the closure and is skipped).
pub fn epithelial_surface(tri: &PeriodicDelaunay, kinds: &[Kind]) -> Vec<PeriodicTriangle> {
    let kind = |im: &Image| kinds[im.0 as usize];
    let mut found: Vec<([Image; 3], PeriodicTriangle)> = Vec::new();
    for f in tri.faces() {
        if kind(&f.opposite) != Kind::Stromal
            || !f.vertices.iter().all(|v| kind(v) == Kind::Epithelial)
        {
            continue;
        }
        let z0 = f.vertices[0].1[2];
        if f.vertices.iter().any(|v| v.1[2] != z0) {
            continue;
        }
        // The face's normal points at the stromal vertex: reverse it so that it points away.
        let oriented = [f.vertices[0], f.vertices[2], f.vertices[1]];
        let o = oriented[0].1;
        let shift = oriented.map(|v| [v.1[0] - o[0], v.1[1] - o[1]]);
        let tri = PeriodicTriangle {
            v: oriented.map(|v| v.0),
            shift,
        };
        // Key: vertices sorted by (node, offset) after translating the smallest node to offset zero.
        let mut key = f.vertices;
        key.sort();
        let base = key[0].1;
        for v in key.iter_mut() {
            v.1 = [v.1[0] - base[0], v.1[1] - base[1], v.1[2] - base[2]];
        }
        found.push((key, tri));
    }
    found.sort_by(|a, b| a.0.cmp(&b.0));
    found.dedup_by(|a, b| a.0 == b.0);
    found.into_iter().map(|(_, t)| t).collect()
}
