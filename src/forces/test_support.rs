//! Test fixtures: periodic lattices with their edges and surface triangles, wrapping, finite differences.

use crate::geometry::{PeriodicBox, PeriodicEdge, PeriodicTriangle, Shift, Vec3};
use rand::Rng;

/// The layer spacing of the published lattice (MODEL.md).
pub const DZ: f64 = 0.738431690356779;

/// A periodic node set with its spring edges and (optionally) surface triangles.
#[derive(Clone, Debug)]
pub struct System {
    pub r: Vec<Vec3>,
    pub kinds: Vec<u8>,
    pub bx: PeriodicBox,
    pub edges: Vec<PeriodicEdge>,
    pub tris: Vec<PeriodicTriangle>,
}

/// Unwrapped lattice position of `(i, j, k)` (any integers) in the published stacking.
fn lattice_pos(i: i64, j: i64, k: i64) -> Vec3 {
    let off = (j.rem_euclid(2) + k.rem_euclid(2)) as f64 / 2.0;
    [i as f64 + off, j as f64 * 3f64.sqrt() / 2.0, k as f64 * DZ]
}

/// Node index and image shift of lattice site `(i, j)` of a layer `nx x ny`.
fn site(nx: i64, ny: i64, i: i64, j: i64) -> (usize, Shift) {
    let (si, sj) = (i.div_euclid(nx), j.div_euclid(ny));
    let idx = (j.rem_euclid(ny) * nx + i.rem_euclid(nx)) as usize;
    (idx, [si as i32, sj as i32])
}

/// The triangles of one layer of the triangular lattice (`2 nx ny`), node index `base + j nx + i`.
fn layer_triangles(nx: i64, ny: i64, base: usize) -> Vec<PeriodicTriangle> {
    let mut tris = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let corners: [[(i64, i64); 3]; 2] = if j % 2 == 0 {
                [
                    [(i, j), (i + 1, j), (i, j + 1)],
                    [(i + 1, j), (i + 1, j + 1), (i, j + 1)],
                ]
            } else {
                [
                    [(i, j), (i + 1, j), (i + 1, j + 1)],
                    [(i, j), (i + 1, j + 1), (i, j + 1)],
                ]
            };
            for c in corners {
                let s: [(usize, Shift); 3] = std::array::from_fn(|k| site(nx, ny, c[k].0, c[k].1));
                tris.push(PeriodicTriangle {
                    v: std::array::from_fn(|k| (s[k].0 + base) as u32),
                    shift: std::array::from_fn(|k| s[k].1),
                });
            }
        }
    }
    tris
}

/// The unique edges of a triangle set, in canonical form.
pub fn triangle_edges(tris: &[PeriodicTriangle]) -> Vec<PeriodicEdge> {
    let mut edges = Vec::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (k, (k + 1) % 3);
            edges.push(canonical_edge(
                t.v[a],
                t.v[b],
                sub_shift(t.shift[b], t.shift[a]),
            ));
        }
    }
    edges.sort();
    edges.dedup();
    edges
}

fn sub_shift(a: Shift, b: Shift) -> Shift {
    [a[0] - b[0], a[1] - b[1]]
}

fn canonical_edge(i: u32, j: u32, shift: Shift) -> PeriodicEdge {
    if i < j || (i == j && shift > [0, 0]) {
        PeriodicEdge { i, j, shift }
    } else {
        PeriodicEdge {
            i: j,
            j: i,
            shift: [-shift[0], -shift[1]],
        }
    }
}

/// A flat triangular sheet `nx x ny` (ny even) of epithelial nodes at z = 0, box `nx x (sqrt3/2) ny`,
/// triangles of the lattice and their edges.
pub fn triangular_sheet(nx: usize, ny: usize) -> System {
    assert!(ny.is_multiple_of(2));
    let (nxi, nyi) = (nx as i64, ny as i64);
    let mut r = Vec::new();
    for j in 0..nyi {
        for i in 0..nxi {
            r.push(lattice_pos(i, j, 0));
        }
    }
    let tris = layer_triangles(nxi, nyi, 0);
    let edges = triangle_edges(&tris);
    let bx = PeriodicBox::new(nx as f64, 3f64.sqrt() / 2.0 * ny as f64);
    let mut s = System {
        kinds: vec![2; r.len()],
        r,
        bx,
        edges,
        tris,
    };
    rewrap(&mut s);
    s
}

/// A flat square sheet `nx x ny` with integer coordinates, each unit square cut along the same diagonal:
/// every angle is 45 or 90 degrees.
pub fn square_sheet(nx: usize, ny: usize) -> System {
    let (nxi, nyi) = (nx as i64, ny as i64);
    let mut r = Vec::new();
    for j in 0..nyi {
        for i in 0..nxi {
            r.push([i as f64, j as f64, 0.0]);
        }
    }
    let mut tris = Vec::new();
    for j in 0..nyi {
        for i in 0..nxi {
            for c in [
                [(i, j), (i + 1, j), (i + 1, j + 1)],
                [(i, j), (i + 1, j + 1), (i, j + 1)],
            ] {
                let s: [(usize, Shift); 3] =
                    std::array::from_fn(|k| site(nxi, nyi, c[k].0, c[k].1));
                tris.push(PeriodicTriangle {
                    v: std::array::from_fn(|k| s[k].0 as u32),
                    shift: std::array::from_fn(|k| s[k].1),
                });
            }
        }
    }
    let edges = triangle_edges(&tris);
    let bx = PeriodicBox::new(nx as f64, ny as f64);
    System {
        kinds: vec![2; r.len()],
        r,
        bx,
        edges,
        tris,
    }
}

/// The published 3D lattice `[nx, ny, nz, ng]`: `ng` ghost layers, `nz - 1` stromal, one epithelial, `ng`
/// ghost layers, bottom to top. Edges join every pair of sites closer than `1.2` (the lattice's 6 in-layer
/// and 3 + 3 inter-layer neighbours); the triangles are those of the epithelial layer.
pub fn lattice_3d(nx: usize, ny: usize, nz: usize, ng: usize) -> System {
    assert!(ny.is_multiple_of(2) && nx >= 3 && ny >= 4);
    let (nxi, nyi) = (nx as i64, ny as i64);
    let nl = nz + 2 * ng;
    let mut kinds = Vec::new();
    let mut r = Vec::new();
    for k in 0..nl {
        let kind = if k < ng || k >= ng + nz {
            0
        } else if k == ng + nz - 1 {
            2
        } else {
            1
        };
        for j in 0..nyi {
            for i in 0..nxi {
                r.push(lattice_pos(i, j, k as i64));
                kinds.push(kind);
            }
        }
    }
    let per_layer = nx * ny;
    let mut edges = Vec::new();
    for k in 0..nl as i64 {
        for j in 0..nyi {
            for i in 0..nxi {
                let a = (k as usize) * per_layer + (j * nxi + i) as usize;
                let pa = lattice_pos(i, j, k);
                for dk in 0..=1i64 {
                    if k + dk >= nl as i64 {
                        continue;
                    }
                    for dj in -2..=2i64 {
                        for di in -2..=2i64 {
                            if dk == 0 && (dj, di) <= (0, 0) {
                                continue; // each in-layer pair once
                            }
                            let pb = lattice_pos(i + di, j + dj, k + dk);
                            let d = [pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]];
                            if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < 1.2 {
                                let (b, s) = site(nxi, nyi, i + di, j + dj);
                                let b = (k + dk) as usize * per_layer + b;
                                edges.push(canonical_edge(a as u32, b as u32, s));
                            }
                        }
                    }
                }
            }
        }
    }
    edges.sort();
    edges.dedup();
    let tris = layer_triangles(nxi, nyi, (ng + nz - 1) * per_layer);
    let bx = PeriodicBox::new(nx as f64, 3f64.sqrt() / 2.0 * ny as f64);
    let mut s = System {
        r,
        kinds,
        bx,
        edges,
        tris,
    };
    rewrap(&mut s);
    s
}

/// Wraps every position into the box and moves the removed periods into the edge and triangle shifts, so
/// that every edge vector and triangle is unchanged. Triangles are put back in canonical form (first
/// vertex shift 0).
pub fn rewrap(s: &mut System) {
    let mut removed = vec![[0i32; 2]; s.r.len()];
    for (p, rm) in s.r.iter_mut().zip(removed.iter_mut()) {
        let (w, sh) = s.bx.wrap(*p);
        *p = w;
        *rm = sh;
    }
    for e in s.edges.iter_mut() {
        let (si, sj) = (removed[e.i as usize], removed[e.j as usize]);
        e.shift = [e.shift[0] + sj[0] - si[0], e.shift[1] + sj[1] - si[1]];
    }
    for t in s.tris.iter_mut() {
        for k in 0..3 {
            let rm = removed[t.v[k] as usize];
            t.shift[k] = [t.shift[k][0] + rm[0], t.shift[k][1] + rm[1]];
        }
        let s0 = t.shift[0];
        for k in 0..3 {
            t.shift[k] = sub_shift(t.shift[k], s0);
        }
    }
}

/// Adds `U(-amp, amp)` to every coordinate of every node, then re-wraps.
pub fn perturb(s: &mut System, rng: &mut impl Rng, amp: f64) {
    for p in s.r.iter_mut() {
        for c in p.iter_mut() {
            *c += rng.random_range(-amp..amp);
        }
    }
    rewrap(s);
}

/// Translates every node by `t`, then re-wraps.
pub fn translate(s: &mut System, t: Vec3) {
    for p in s.r.iter_mut() {
        for d in 0..3 {
            p[d] += t[d];
        }
    }
    rewrap(s);
}

/// Central finite difference `-(U(x + h e) - U(x - h e)) / (2h)` of `energy` for every coordinate of the
/// nodes in `nodes`: the force that `energy` implies. The step is divided by the exactly representable
/// difference of the two perturbed coordinates.
pub fn fd_forces(
    r: &[Vec3],
    nodes: &[usize],
    h: f64,
    mut energy: impl FnMut(&[Vec3]) -> f64,
) -> Vec<(usize, Vec3)> {
    let mut x = r.to_vec();
    let mut out = Vec::new();
    for &i in nodes {
        let mut f = [0.0; 3];
        for d in 0..3 {
            let x0 = x[i][d];
            let (xp, xm) = (x0 + h, x0 - h);
            x[i][d] = xp;
            let up = energy(&x);
            x[i][d] = xm;
            let um = energy(&x);
            x[i][d] = x0;
            f[d] = -(up - um) / (xp - xm);
        }
        out.push((i, f));
    }
    out
}

/// `max_i |f_fd - f_an|_inf / max_i |f_an|_inf` over the nodes of `fd`: the relative error of the
/// analytic forces, in the infinity norm over the whole configuration.
pub fn rel_error(fd: &[(usize, Vec3)], analytic: &[Vec3]) -> f64 {
    let mut err: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for &(i, f) in fd {
        for d in 0..3 {
            err = err.max((f[d] - analytic[i][d]).abs());
            scale = scale.max(analytic[i][d].abs());
        }
    }
    assert!(
        scale > 0.0,
        "analytic forces are all zero: the comparison would prove nothing"
    );
    err / scale
}

/// `max_i |f_i|_inf`.
pub fn max_abs(f: &[Vec3]) -> f64 {
    f.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()))
}
