//! Validation: the triangulation is a periodic triangulation of the 3-torus, and Delaunay.
//!
//! Checks, all exact except the volume sum:
//! - every tetrahedron is positively oriented (exact orient3d on the images);
//! - every face is shared by exactly two tetrahedra, which lie on opposite sides of it (exact), and
//!   the stored adjacency names that neighbour and its shift;
//! - no tetrahedron repeats a vertex (two images of one node are allowed);
//! - the volumes sum to `lx ly lz` within a relative `1e-9`;
//! - the Euler characteristic `V - E + F - T` is 0 (with `F = 2T`);
//! - the edge list is exactly the set of tetrahedron edges;
//! - Delaunay: no image of any point is inside any tetrahedron's circumsphere, in the perturbed sense
//!   (`insphere_sos < 0` for every image that is not a vertex). Candidates are the points near the
//!   circumsphere, found with a uniform grid over the base positions and every image offset whose
//!   translate of the sphere meets the points' bounding box.

use super::build::{circumsphere, pair_faces, volume, volume_matches};
use super::grid::Grid;
use super::predicates::{Frame, Image};
use super::{Edge, Offset, PeriodicDelaunay, FACE};
use crate::geometry::Vec3;

/// The part of [`validate`] that needs no positions: every face is shared by exactly two tetrahedra,
/// and the stored adjacency names, across each face, the neighbour and shift the faces define. Returns
/// that adjacency.
pub(crate) fn stored_adjacency_matches(
    tri: &PeriodicDelaunay,
) -> Result<Vec<[(u32, Offset); 4]>, String> {
    let tets = &tri.tets;
    let adj = pair_faces(tets)?;
    // The stored adjacency (what walks, flips, the certificate and the incremental operations read)
    // is the one the faces define.
    if tri.adjacent.len() != tets.len() {
        return Err(format!(
            "{} adjacency entries for {} tetrahedra",
            tri.adjacent.len(),
            tets.len()
        ));
    }
    for (t, (stored, want)) in tri.adjacent.rows().zip(&adj).enumerate() {
        if let Some(k) = (0..4).find(|&k| stored[k] != want[k]) {
            return Err(format!(
                "stored neighbour of tetrahedron {t} across face {k} is {:?}, its face is shared with {:?}",
                stored[k], want[k]
            ));
        }
    }
    Ok(adj)
}

pub(crate) fn validate(tri: &PeriodicDelaunay, points: &[Vec3]) -> Result<(), String> {
    let n = tri.n;
    if points.len() != n {
        return Err(format!(
            "{} points given, triangulation has {n} nodes",
            points.len()
        ));
    }
    let f = tri.frame(points.to_vec());
    let tets = &tri.tets;
    if tets.is_empty() {
        return Err("no tetrahedra".into());
    }
    for (t, v) in tets.iter().enumerate() {
        if v.iter().any(|x| x.0 as usize >= n) {
            return Err(format!("tetrahedron {t} {v:?} names a node out of range"));
        }
        if v.iter().enumerate().any(|(i, a)| v[i + 1..].contains(a)) {
            return Err(format!("tetrahedron {t} {v:?} repeats a vertex"));
        }
        // det[b-a, c-a, d-a] > 0  <=>  robust orient3d(b, a, c, d) > 0
        if f.orient3d([v[1], v[0], v[2], v[3]]) <= 0 {
            return Err(format!("tetrahedron {t} {v:?} is not positively oriented"));
        }
    }
    let adj = stored_adjacency_matches(tri)?;
    for (t, v) in tets.iter().enumerate() {
        for k in 0..4 {
            let (u, s) = adj[t][k];
            let w = tets.row(u as usize);
            let w = w.map(|(m, o)| (m, [o[0] + s[0], o[1] + s[1], o[2] + s[2]]));
            let face: Vec<Image> = FACE[k].iter().map(|&m| v[m]).collect();
            let Some(ku) = (0..4).find(|&m| !face.contains(&w[m])) else {
                return Err(format!("tetrahedra {t} and {u} coincide"));
            };
            if (0..4).filter(|&m| face.contains(&w[m])).count() != 3 {
                return Err(format!(
                    "tetrahedra {t} and {u} do not share face {k} of {t} in a common frame"
                ));
            }
            let s1 = f.orient3d([face[0], face[1], face[2], v[k]]);
            let s2 = f.orient3d([face[0], face[1], face[2], w[ku]]);
            if s1 == 0 || s1 != -s2 {
                return Err(format!(
                    "tetrahedra {t} and {u} are on the same side of their common face"
                ));
            }
        }
    }
    let vol: f64 = tets.iter().map(|v| volume(&f, v)).sum();
    let want = tri.lx * tri.ly * tri.lz;
    if !volume_matches(vol, want) {
        return Err(format!(
            "volumes sum to {vol}, the 3-torus has volume {want}"
        ));
    }
    let mut edges: Vec<Edge> = Vec::new();
    for v in tets {
        for i in 0..4 {
            for j in i + 1..4 {
                edges.push(Edge::between(v[i], v[j]));
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    if edges != tri.edges {
        return Err("the edge list is not the set of tetrahedron edges".into());
    }
    let euler = n as i64 - edges.len() as i64 + 2 * tets.len() as i64 - tets.len() as i64;
    if euler != 0 {
        return Err(format!(
            "Euler characteristic V - E + F - T = {euler}, a 3-torus has 0"
        ));
    }
    let mut want: Vec<Vec<Image>> = vec![Vec::new(); n];
    for e in &edges {
        want[e.i as usize].push((e.j, e.shift));
        want[e.j as usize].push((e.i, [-e.shift[0], -e.shift[1], -e.shift[2]]));
    }
    for (i, w) in want.iter_mut().enumerate() {
        let mut mine: Vec<Image> = tri.neighbours(i).to_vec();
        mine.sort_unstable();
        w.sort_unstable();
        if &mine != w {
            return Err(format!(
                "neighbour list of node {i} does not match the edges"
            ));
        }
    }
    check_empty_spheres(&f, tets)
}

fn check_empty_spheres(f: &Frame, tets: &super::adjacency::Quads) -> Result<(), String> {
    let grid = Grid::new(&f.base);
    for (t, v) in tets.iter().enumerate() {
        // Robust's orientation for the insphere sign convention.
        let rv = [v[1], v[0], v[2], v[3]];
        let (c, r, err) = circumsphere(f, rv);
        let rr = r + 2.0 * err + 1e-9 * (r + 1.0);
        grid.for_each_near(f, c, rr, |im| {
            if v.contains(&im) || f.insphere_sos([rv[0], rv[1], rv[2], rv[3], im]) < 0 {
                return Ok(());
            }
            Err(format!(
                "image {im:?} is inside the circumsphere of tetrahedron {t} {v:?}"
            ))
        }, |o| format!("the circumsphere of tetrahedron {t} {v:?} reaches images at offset {o:?}, beyond what an image can hold"))?;
    }
    Ok(())
}
