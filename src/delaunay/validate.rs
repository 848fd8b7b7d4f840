//! Validation: the triangulation is a periodic triangulation of the 3-torus, and Delaunay.
//!
//! Checks, all exact except the volume sum:
//! - every tetrahedron is positively oriented (exact orient3d on the images);
//! - every face is shared by exactly two tetrahedra, which lie on opposite sides of it (exact);
//! - no tetrahedron holds two images of one node;
//! - the volumes sum to `lx ly lz` within a relative `1e-9`;
//! - the Euler characteristic `V - E + F - T` is 0 (with `F = 2T`);
//! - the edge list is exactly the set of tetrahedron edges;
//! - Delaunay: no image of any point is inside any tetrahedron's circumsphere, in the perturbed sense
//!   (`insphere_sos < 0` for every image that is not a vertex). Candidates are the points near the
//!   circumsphere, found with a uniform grid over the base positions and every image offset whose
//!   translate of the sphere meets the points' bounding box.

use super::build::{circumsphere, pair_faces, volume};
use super::predicates::{Frame, Image};
use super::{Edge, PeriodicDelaunay, FACE};
use crate::geometry::Vec3;

pub(crate) fn validate(tri: &PeriodicDelaunay, points: &[Vec3]) -> Result<(), String> {
    let n = tri.n;
    if points.len() != n {
        return Err(format!(
            "{} points given, triangulation has {n} nodes",
            points.len()
        ));
    }
    let f = Frame {
        base: points.to_vec(),
        len: [tri.lx, tri.ly, tri.lz],
    };
    let tets = &tri.tets;
    if tets.is_empty() {
        return Err("no tetrahedra".into());
    }
    for (t, v) in tets.iter().enumerate() {
        if v.iter().any(|x| x.0 as usize >= n) {
            return Err(format!("tetrahedron {t} {v:?} names a node out of range"));
        }
        for i in 0..4 {
            for j in i + 1..4 {
                if v[i].0 == v[j].0 {
                    return Err(format!(
                        "tetrahedron {t} {v:?} holds two images of node {}",
                        v[i].0
                    ));
                }
            }
        }
        // det[b-a, c-a, d-a] > 0  <=>  robust orient3d(b, a, c, d) > 0
        if f.orient3d([v[1], v[0], v[2], v[3]]) <= 0 {
            return Err(format!("tetrahedron {t} {v:?} is not positively oriented"));
        }
    }
    let adj = pair_faces(tets)?;
    for (t, v) in tets.iter().enumerate() {
        for k in 0..4 {
            let (u, s) = adj[t][k];
            let w = tets[u as usize];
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
    let vol: f64 = tets.iter().map(|&v| volume(&f, v)).sum();
    let want = tri.lx * tri.ly * tri.lz;
    if !((vol - want).abs() <= 1e-9 * want) {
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
    for i in 0..n {
        let mut mine: Vec<Image> = tri.neighbours(i).to_vec();
        mine.sort_unstable();
        let mut want: Vec<Image> = Vec::new();
        for e in &edges {
            if e.i as usize == i {
                want.push((e.j, e.shift));
            }
            if e.j as usize == i {
                want.push((e.i, [-e.shift[0], -e.shift[1], -e.shift[2]]));
            }
        }
        want.sort_unstable();
        if mine != want {
            return Err(format!(
                "neighbour list of node {i} does not match the edges"
            ));
        }
    }
    check_empty_spheres(&f, tets)
}

/// The uniform grid over the base positions.
struct Grid {
    lo: [f64; 3],
    cell: [f64; 3],
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    fn new(points: &[Vec3]) -> Grid {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let ext = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(1e-300));
        let vol: f64 = ext.iter().product();
        let h = (vol / points.len() as f64).cbrt();
        let dims = [0, 1, 2].map(|k| ((ext[k] / h).ceil() as usize).clamp(1, 256));
        let cell = [0, 1, 2].map(|k| ext[k] / dims[k] as f64);
        let ncell = dims[0] * dims[1] * dims[2];
        let mut count = vec![0u32; ncell + 1];
        let idx: Vec<usize> = points
            .iter()
            .map(|p| {
                let c = [0, 1, 2].map(|k| (((p[k] - lo[k]) / cell[k]) as usize).min(dims[k] - 1));
                (c[2] * dims[1] + c[1]) * dims[0] + c[0]
            })
            .collect();
        for &c in &idx {
            count[c + 1] += 1;
        }
        for c in 0..ncell {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; points.len()];
        for (i, &c) in idx.iter().enumerate() {
            items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        Grid {
            lo,
            cell,
            dims,
            start: count,
            items,
        }
    }

    /// Cell index range along axis `k` covering `[a, b]`, or None if it misses the grid.
    fn range(&self, k: usize, a: f64, b: f64) -> Option<(usize, usize)> {
        let top = self.lo[k] + self.cell[k] * self.dims[k] as f64;
        if b < self.lo[k] || a > top {
            return None;
        }
        let i0 = ((a - self.lo[k]) / self.cell[k]).floor().max(0.0) as usize;
        let i1 =
            (((b - self.lo[k]) / self.cell[k]).floor().max(0.0) as usize).min(self.dims[k] - 1);
        Some((i0.min(self.dims[k] - 1), i1))
    }
}

fn check_empty_spheres(f: &Frame, tets: &[[Image; 4]]) -> Result<(), String> {
    let grid = Grid::new(&f.base);
    for (t, v) in tets.iter().enumerate() {
        // Robust's orientation for the insphere sign convention.
        let rv = [v[1], v[0], v[2], v[3]];
        let (c, r, err) = circumsphere(f, rv);
        let rr = r + 2.0 * err + 1e-9 * (r + 1.0);
        // Image offsets whose translate of the sphere can meet the points.
        let mut orange = [(0i32, 0i32); 3];
        for k in 0..3 {
            let l = f.len[k];
            let top = grid.lo[k] + grid.cell[k] * grid.dims[k] as f64;
            orange[k] = (
                ((c[k] - rr - top) / l).floor() as i32,
                ((c[k] + rr - grid.lo[k]) / l).ceil() as i32,
            );
        }
        for ox in orange[0].0..=orange[0].1 {
            for oy in orange[1].0..=orange[1].1 {
                for oz in orange[2].0..=orange[2].1 {
                    let o = [ox, oy, oz];
                    let cs = [0, 1, 2].map(|k| c[k] - o[k] as f64 * f.len[k]);
                    let Some(rx) = grid.range(0, cs[0] - rr, cs[0] + rr) else {
                        continue;
                    };
                    let Some(ry) = grid.range(1, cs[1] - rr, cs[1] + rr) else {
                        continue;
                    };
                    let Some(rz) = grid.range(2, cs[2] - rr, cs[2] + rr) else {
                        continue;
                    };
                    for iz in rz.0..=rz.1 {
                        for iy in ry.0..=ry.1 {
                            for ix in rx.0..=rx.1 {
                                let cell = (iz * grid.dims[1] + iy) * grid.dims[0] + ix;
                                for &q in &grid.items
                                    [grid.start[cell] as usize..grid.start[cell + 1] as usize]
                                {
                                    let im = (q, o);
                                    if v.contains(&im) {
                                        continue;
                                    }
                                    let p = f.base[q as usize];
                                    let d2: f64 = (0..3).map(|k| (p[k] - cs[k]).powi(2)).sum();
                                    if d2 > rr * rr {
                                        continue;
                                    }
                                    if f.insphere_sos([rv[0], rv[1], rv[2], rv[3], im]) >= 0 {
                                        return Err(format!(
                                            "image {im:?} is inside the circumsphere of tetrahedron {t} {v:?}"
                                        ));
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
