//! Diagnostic for the issue 5 note: how often the epithelial surface S^E of MODEL.md is not a closed
//! surface on the relaxation lattice, taken (a) from the one triangulation of all nodes (ghosts included:
//! the engine's connectivity) and (b) from a triangulation of the cells only (what the published code used
//! for springs and bending), on the same positions.
//! Run: cargo run --release --example surface_holes
use epithelium::connectivity::epithelial_surface;
use epithelium::delaunay::PeriodicDelaunay;
use epithelium::geometry::PeriodicTriangle;
use epithelium::{new_lattice, Kind, LatticeSize, Model, Params};
use std::collections::HashMap;

/// Whether the triangles form a closed surface with 2 triangles per vertex (a torus: each edge in two).
fn closed(tris: &[PeriodicTriangle], vertices: usize) -> bool {
    let mut c: HashMap<(u32, u32, [i32; 2]), i32> = HashMap::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (
                (t.v[k], t.shift[k]),
                (t.v[(k + 1) % 3], t.shift[(k + 1) % 3]),
            );
            let (a, b) = if a.0 <= b.0 { (a, b) } else { (b, a) };
            *c.entry((a.0, b.0, [b.1[0] - a.1[0], b.1[1] - a.1[1]]))
                .or_insert(0) += 1;
        }
    }
    tris.len() == 2 * vertices && c.values().all(|&v| v == 2)
}

/// S^E from the triangulation of the cells alone (faces whose stromal opposite vertex is not across the
/// z gap), in node indices.
fn cells_only_surface(m: &Model) -> Vec<PeriodicTriangle> {
    let t = m.tissue();
    let cells: Vec<usize> = (0..t.len())
        .filter(|&i| t.kinds()[i] != Kind::Ghost)
        .collect();
    let pos: Vec<_> = cells
        .iter()
        .map(|&i| t.periodic_box().wrap(t.positions()[i]).0)
        .collect();
    let kinds: Vec<Kind> = cells.iter().map(|&i| t.kinds()[i]).collect();
    let tri = PeriodicDelaunay::build(&pos, t.periodic_box()).unwrap();
    let mut out = Vec::new();
    for f in tri.faces() {
        let z0 = f.vertices[0].1[2];
        if kinds[f.opposite.0 as usize] != Kind::Stromal
            || f.opposite.1[2] != z0
            || !f
                .vertices
                .iter()
                .all(|v| kinds[v.0 as usize] == Kind::Epithelial && v.1[2] == z0)
        {
            continue;
        }
        let o = f.vertices[0].1;
        let mut key: Vec<(u32, [i8; 2])> = f
            .vertices
            .iter()
            .map(|v| (cells[v.0 as usize] as u32, [v.1[0] - o[0], v.1[1] - o[1]]))
            .collect();
        key.sort();
        let b = key[0].1;
        out.push(PeriodicTriangle {
            v: [key[0].0, key[1].0, key[2].0],
            shift: [0, 1, 2].map(|k| [0, 1].map(|d| i32::from(key[k].1[d] - b[d]))),
        });
    }
    out.sort_by_key(|t| (t.v, t.shift));
    out.dedup();
    out
}

fn main() {
    for amp in [0.1, 0.25] {
        let (mut all0, mut all1, mut cell0, mut cell1) = (0, 0, 0, 0);
        for seed in 1..=20 {
            let t = new_lattice(
                LatticeSize {
                    nx: 8,
                    ny: 10,
                    nz: 2,
                    ng: 1,
                },
                [amp; 3],
                Params::default(),
                seed,
            )
            .unwrap();
            let mut m = Model::new(t).unwrap();
            let e = m
                .tissue()
                .kinds()
                .iter()
                .filter(|k| **k == Kind::Epithelial)
                .count();
            let surface = |m: &Model| {
                epithelial_surface(m.connectivity().triangulation(), m.tissue().kinds())
            };
            all0 += closed(&surface(&m), e) as usize;
            cell0 += closed(&cells_only_surface(&m), e) as usize;
            m.step(500).unwrap();
            all1 += closed(&surface(&m), e) as usize;
            cell1 += closed(&cells_only_surface(&m), e) as usize;
        }
        println!(
            "perturbation {amp}: S^E closed in {all0}/20 tissues at t = 0 and {all1}/20 at t = 0.5 h (all-node triangulation); \
             cells-only triangulation on the same positions: {cell0}/20 and {cell1}/20"
        );
    }
}
