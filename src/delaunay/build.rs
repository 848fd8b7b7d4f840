//! Construction: input checks, the image cloud, Bowyer–Watson, extraction, certification, output.
//!
//! Why a cloud and not a CGAL-style periodic triangulation on the torus: the cloud needs no multi-sheet
//! covering or offset bookkeeping during insertion (the Bowyer–Watson core is the plain Euclidean one),
//! and its correctness is certified after the fact (every extracted tetrahedron's circumsphere lies in
//! the region where the cloud equals the infinite periodic set, and every face is shared by exactly two
//! extracted tetrahedra). The price is the images in the margin: about `(1 + 2m/lx)(1 + 2m/ly)
//! (1 + 2m/lz)` times the points, 1.3x to 4x for the boxes of the model.

use super::bowyer_watson::{hilbert_index, CloudTriangulation};
use super::expansion as ex;
use super::predicates::{key_cmp, Frame, Image};
use super::{DelaunayError, Edge, Offset, Options, PeriodicDelaunay, FACE};
use crate::geometry::{PeriodicBox, Vec3};
use std::collections::{HashMap, HashSet};

const U: f64 = f64::EPSILON * 0.5;
const MAX_ROUNDS: usize = 8;

/// Checks the input and returns `(zmin, zmax)`.
pub(crate) fn check_input(
    points: &[Vec3],
    pbox: PeriodicBox,
    options: &Options,
) -> Result<(f64, f64), DelaunayError> {
    let (lx, ly) = (pbox.lx, pbox.ly);
    if !(lx.is_finite() && ly.is_finite() && lx > 0.0 && ly > 0.0) {
        return Err(DelaunayError::InvalidBox { lx, ly });
    }
    if !(options.gap.is_finite() && options.gap > 0.0) {
        return Err(DelaunayError::InvalidGap { gap: options.gap });
    }
    for (index, p) in points.iter().enumerate() {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(DelaunayError::NonFinite { index, point: *p });
        }
        if !pbox.contains(*p) {
            return Err(DelaunayError::OutsideBox {
                index,
                point: *p,
                lx,
                ly,
            });
        }
    }
    if points.len() < 4 {
        return Err(DelaunayError::TooFewPoints { n: points.len() });
    }
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_unstable_by(|&a, &b| points[a].partial_cmp(&points[b]).unwrap().then(a.cmp(&b)));
    for w in order.windows(2) {
        if points[w[0]] == points[w[1]] {
            return Err(DelaunayError::Coincident {
                first: w[0],
                second: w[1],
                point: points[w[0]],
            });
        }
    }
    // Exact coplanarity: find three non-collinear points, then one off their plane.
    let c = |p: Vec3| robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    };
    let c2 = |p: Vec3, i: usize, j: usize| robust::Coord { x: p[i], y: p[j] };
    let p0 = points[0];
    let p1 = points[1];
    let collinear = |q: Vec3| {
        [(0, 1), (1, 2), (0, 2)]
            .iter()
            .all(|&(i, j)| robust::orient2d(c2(p0, i, j), c2(p1, i, j), c2(q, i, j)) == 0.0)
    };
    let Some(i2) = (2..points.len()).find(|&k| !collinear(points[k])) else {
        return Err(DelaunayError::Coplanar { n: points.len() });
    };
    let p2 = points[i2];
    if !points
        .iter()
        .any(|&q| robust::orient3d(c(p0), c(p1), c(p2), c(q)) != 0.0)
    {
        return Err(DelaunayError::Coplanar { n: points.len() });
    }
    let zmin = points.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    let zmax = points
        .iter()
        .map(|p| p[2])
        .fold(f64::NEG_INFINITY, f64::max);
    Ok((zmin, zmax))
}

/// Circumcentre (absolute coordinates of the frame of the images), radius, and a bound on the error
/// of both. Floating point when the tetrahedron is well shaped, otherwise from exact expansions
/// rounded once at the end.
pub(crate) fn circumsphere(f: &Frame, v: [Image; 4]) -> ([f64; 3], f64, f64) {
    let b0 = f.base[v[0].0 as usize];
    let rel = |p: Image| {
        let b = f.base[p.0 as usize];
        [0, 1, 2].map(|k| (b[k] - b0[k]) + (p.1[k] - v[0].1[k]) as f64 * f.len[k])
    };
    let (u, w1, w2) = (rel(v[1]), rel(v[2]), rel(v[3]));
    let cr = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dt = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (vw, wu, uv) = (cr(w1, w2), cr(w2, u), cr(u, w1));
    let det = dt(u, vw);
    let (nu, nv, nw) = (dt(u, u), dt(w1, w1), dt(w2, w2));
    let lmin = nu.min(nv).min(nw).sqrt();
    let lmax = nu.max(nv).max(nw).sqrt();
    let cond = (nu * nv * nw).sqrt() / det.abs();
    let a = f.coord(v[0]);
    let scale = a.iter().fold(0.0f64, |s, x| s.max(x.abs())) + lmax;
    // Absolute error of the rounded coordinate differences.
    let eta = 4.0 * U * scale;
    let (off, err) = if cond < 1e4 {
        let off = [0, 1, 2].map(|k| (nu * vw[k] + nv * wu[k] + nw * uv[k]) / (2.0 * det));
        let r = dt(off, off).sqrt();
        (off, 64.0 * cond * (eta / lmin + U) * (r + lmax))
    } else {
        let e = [v[1], v[2], v[3]].map(|p| f.ex_rel(p, v[0]));
        let ecr = |a: &[ex::Expansion; 3], b: &[ex::Expansion; 3]| {
            [(1, 2), (2, 0), (0, 1)]
                .map(|(i, j)| ex::diff(&ex::mul(&a[i], &b[j]), &ex::mul(&a[j], &b[i])))
        };
        let edt = |a: &[ex::Expansion; 3], b: &[ex::Expansion; 3]| {
            ex::sum(
                &ex::sum(&ex::mul(&a[0], &b[0]), &ex::mul(&a[1], &b[1])),
                &ex::mul(&a[2], &b[2]),
            )
        };
        let (vw, wu, uv) = (ecr(&e[1], &e[2]), ecr(&e[2], &e[0]), ecr(&e[0], &e[1]));
        let den = ex::estimate(&ex::scale(&edt(&e[0], &vw), 2.0));
        let (nu, nv, nw) = (edt(&e[0], &e[0]), edt(&e[1], &e[1]), edt(&e[2], &e[2]));
        let off = [0, 1, 2].map(|k| {
            let num = ex::sum(
                &ex::sum(&ex::mul(&nu, &vw[k]), &ex::mul(&nv, &wu[k])),
                &ex::mul(&nw, &uv[k]),
            );
            ex::estimate(&num) / den
        });
        let r = dt(off, off).sqrt();
        (off, 1e-12 * (r + lmax))
    };
    let c = [0, 1, 2].map(|k| a[k] + off[k]);
    let r = dt(off, off).sqrt();
    (c, r, err + eta)
}

/// Translates a tetrahedron (or face) so that its smallest image has offset zero.
pub(crate) fn normalise<const N: usize>(v: [Image; N]) -> ([Image; N], Offset) {
    let m = v.iter().copied().min_by(|a, b| key_cmp(*a, *b)).unwrap();
    let t = [-m.1[0], -m.1[1], -m.1[2]];
    (
        v.map(|(n, o)| (n, [o[0] + t[0], o[1] + t[1], o[2] + t[2]])),
        t,
    )
}

fn sorted<const N: usize>(mut v: [Image; N]) -> [Image; N] {
    v.sort_unstable();
    v
}

/// Signed volume `det[b-a, c-a, d-a] / 6` in floating point.
pub(crate) fn volume(f: &Frame, v: [Image; 4]) -> f64 {
    let b0 = f.base[v[0].0 as usize];
    let rel = |p: Image| {
        let b = f.base[p.0 as usize];
        [0, 1, 2].map(|k| (b[k] - b0[k]) + (p.1[k] - v[0].1[k]) as f64 * f.len[k])
    };
    let (u, w1, w2) = (rel(v[1]), rel(v[2]), rel(v[3]));
    (u[0] * (w1[1] * w2[2] - w1[2] * w2[1]) - u[1] * (w1[0] * w2[2] - w1[2] * w2[0])
        + u[2] * (w1[0] * w2[1] - w1[1] * w2[0]))
        / 6.0
}

/// Outcome of one cloud build: certified tetrahedra (robust orientation), or the margins needed.
enum Round {
    Certified(Vec<[Image; 4]>),
    Grow([f64; 3]),
}

fn cloud_round(
    f: &Frame,
    n: usize,
    zmin: f64,
    m: [f64; 3],
    spacing: f64,
) -> Result<Round, DelaunayError> {
    let [lx, ly, lz] = f.len;
    let lo = [-m[0], -m[1], zmin - m[2]];
    let hi = [lx + m[0], ly + m[1], zmin + lz + m[2]];
    let kmax = [0, 1, 2].map(|k| (m[k] / f.len[k]).ceil() as i32 + 1);
    let mut cloud: Vec<Image> = Vec::new();
    for node in 0..n as u32 {
        for ox in -kmax[0]..=kmax[0] {
            for oy in -kmax[1]..=kmax[1] {
                for oz in -kmax[2]..=kmax[2] {
                    let im = (node, [ox, oy, oz]);
                    let c = f.coord(im);
                    if (0..3).all(|k| c[k] >= lo[k] && c[k] < hi[k]) {
                        cloud.push(im);
                    }
                }
            }
        }
    }
    // Hilbert order over the cloud's bounding box.
    let bits = 16;
    let q = ((1u64 << bits) - 1) as f64;
    let mut keyed: Vec<(u64, Image)> = cloud
        .iter()
        .map(|&im| {
            let c = f.coord(im);
            let g =
                [0, 1, 2].map(|k| (((c[k] - lo[k]) / (hi[k] - lo[k])).clamp(0.0, 1.0) * q) as u32);
            (hilbert_index(g, bits), im)
        })
        .collect();
    keyed.sort_unstable_by_key(|x| x.0);
    let mut pts: Vec<Image> = keyed.into_iter().map(|x| x.1).collect();
    let np = pts.len();
    // Super-tetrahedron: inradius 20 half-diagonals around the cloud box.
    let mut fr = f.clone();
    fr.base.truncate(n);
    let c = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let h = 0.5 * ((0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>()).sqrt();
    let s = (20.0 * h * 3f64.sqrt()).ceil();
    let dirs = [
        [1.0, 1.0, 1.0],
        [1.0, -1.0, -1.0],
        [-1.0, 1.0, -1.0],
        [-1.0, -1.0, 1.0],
    ];
    for d in dirs {
        fr.base.push([0, 1, 2].map(|k| c[k] + s * d[k]));
    }
    let mut sup: Vec<Image> = (0..4).map(|i| ((n + i) as u32, [0, 0, 0])).collect();
    if fr.orient3d([sup[0], sup[1], sup[2], sup[3]]) < 0 {
        sup.swap(0, 1);
    }
    pts.extend(sup);
    let mut tri = CloudTriangulation::new(pts);
    let (mut cav, mut bnd, mut links) = (Vec::new(), Vec::new(), HashMap::new());
    for p in 0..np as u32 {
        if !tri.insert(&fr, p, &mut cav, &mut bnd, &mut links) {
            return Err(DelaunayError::Failed {
                reason: format!("could not locate cloud point {p}"),
            });
        }
    }
    // Extract the tetrahedra whose circumcentre lies in the fundamental cell, certify them.
    let cell_lo = [0.0, 0.0, zmin];
    let cell_hi = [lx, ly, zmin + lz];
    let tol = 8.0
        * U
        * (hi[0]
            .abs()
            .max(hi[1].abs())
            .max(hi[2].abs())
            .max(lo[2].abs())
            + 1.0);
    let mut need = [0.0f64; 3];
    let mut grow = false;
    let mut seen: HashSet<[Image; 4]> = HashSet::new();
    let mut out = Vec::new();
    for t in 0..tri.verts.len() {
        if !tri.alive[t] {
            continue;
        }
        let v = tri.verts[t].map(|x| tri.points[x as usize]);
        let has_super = v.iter().any(|x| x.0 as usize >= n);
        let (cc, r, err) = circumsphere(&fr, v);
        if !(0..3).all(|k| cc[k] >= cell_lo[k] - err && cc[k] < cell_hi[k] + err) {
            continue;
        }
        if has_super {
            grow = true;
            continue;
        }
        let rr = r + err + tol;
        let mut ok = true;
        for k in 0..3 {
            if cc[k] - rr <= lo[k] || cc[k] + rr >= hi[k] {
                ok = false;
            }
            need[k] = need[k]
                .max(cell_lo[k] - (cc[k] - rr))
                .max(cc[k] + rr - cell_hi[k]);
        }
        if !ok {
            grow = true;
            continue;
        }
        let (nv, _) = normalise(v);
        if seen.insert(sorted(nv)) {
            out.push(nv);
        }
    }
    if grow {
        let mut m2 = [0, 1, 2].map(|k| m[k].max(1.1 * need[k] + 0.1 * spacing));
        if m2 == m {
            m2 = m.map(|x| 1.5 * x);
        }
        return Ok(Round::Grow(m2));
    }
    Ok(Round::Certified(out))
}

pub(crate) fn build(
    points: &[Vec3],
    pbox: PeriodicBox,
    options: &Options,
) -> Result<PeriodicDelaunay, DelaunayError> {
    let (zmin, zmax) = check_input(points, pbox, options)?;
    let n = points.len();
    let lz = (zmax - zmin) + options.gap;
    let f = Frame {
        base: points.to_vec(),
        len: [pbox.lx, pbox.ly, lz],
    };
    let spacing = (pbox.lx * pbox.ly * lz / n as f64).cbrt();
    let mut m = [
        2.0 * spacing + 0.5 * options.gap,
        2.0 * spacing + 0.5 * options.gap,
        2.0 * spacing,
    ];
    let lmax = pbox.lx.max(pbox.ly).max(lz);
    for round in 1..=MAX_ROUNDS {
        match cloud_round(&f, n, zmin, m, spacing)? {
            Round::Grow(m2) => {
                if m2.iter().any(|&x| x > 3.0 * lmax + 4.0 * spacing) {
                    break;
                }
                m = m2;
            }
            Round::Certified(tets) => return finish(&f, n, zmin, options.gap, tets, m, round),
        }
    }
    Err(DelaunayError::Failed {
        reason: format!("margin did not converge (last {m:?})"),
    })
}

/// Checks the tie-break condition, orients for output, pairs faces and builds the edge and neighbour
/// arrays.
fn finish(
    f: &Frame,
    n: usize,
    zmin: f64,
    gap: f64,
    tets: Vec<[Image; 4]>,
    margin: [f64; 3],
    rounds: usize,
) -> Result<PeriodicDelaunay, DelaunayError> {
    let [lx, ly, lz] = f.len;
    let min_period = lx.min(ly).min(lz);
    // Tie-break condition: no tetrahedron holds two images of one node, and no image of one of its
    // nodes lies on its circumsphere (then every perturbed predicate that decided it compared
    // distinct nodes only, so the perturbation is keyed on the node index alone).
    for v in &tets {
        let (c, r, err) = circumsphere(f, *v);
        for i in 0..4 {
            for j in i + 1..4 {
                if v[i].0 == v[j].0 {
                    return Err(DelaunayError::BoxTooSmall {
                        node: v[i].0,
                        diameter: 2.0 * r,
                        min_period,
                    });
                }
            }
        }
        if 2.0 * (r + err) < min_period {
            continue;
        }
        for &(node, o) in v {
            let k = [0, 1, 2].map(|d| ((r + err) / f.len[d]).ceil() as i32 + 1);
            for ox in -k[0]..=k[0] {
                for oy in -k[1]..=k[1] {
                    for oz in -k[2]..=k[2] {
                        if [ox, oy, oz] == [0, 0, 0] {
                            continue;
                        }
                        let q = (node, [o[0] + ox, o[1] + oy, o[2] + oz]);
                        let qc = f.coord(q);
                        let d2: f64 = (0..3).map(|d| (qc[d] - c[d]).powi(2)).sum();
                        if d2.sqrt() > r + 2.0 * err + 1e-9 * (r + 1.0) {
                            continue;
                        }
                        if f.insphere([v[0], v[1], v[2], v[3], q]) == 0 {
                            return Err(DelaunayError::BoxTooSmall {
                                node,
                                diameter: 2.0 * r,
                                min_period,
                            });
                        }
                    }
                }
            }
        }
    }
    // Output orientation: det[b-a, c-a, d-a] > 0, i.e. robust's orient3d < 0: swap two vertices.
    let tets: Vec<[Image; 4]> = tets.into_iter().map(|v| [v[1], v[0], v[2], v[3]]).collect();
    let vol: f64 = tets.iter().map(|&v| volume(f, v)).sum();
    let want = lx * ly * lz;
    if !((vol - want).abs() <= 1e-9 * want) {
        return Err(DelaunayError::Failed {
            reason: format!("volumes sum to {vol}, box volume {want}"),
        });
    }
    let adjacent = pair_faces(&tets).map_err(|reason| DelaunayError::Failed { reason })?;
    let mut edges: Vec<Edge> = Vec::with_capacity(tets.len() * 2);
    for v in &tets {
        for i in 0..4 {
            for j in i + 1..4 {
                edges.push(Edge::between(v[i], v[j]));
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    let mut count = vec![0u32; n + 1];
    for e in &edges {
        count[e.i as usize] += 1;
        count[e.j as usize] += 1;
    }
    let mut nbr_start = vec![0u32; n + 1];
    for i in 0..n {
        nbr_start[i + 1] = nbr_start[i] + count[i];
    }
    let mut fill = nbr_start.clone();
    let mut nbr = vec![(0u32, [0i32; 3]); nbr_start[n] as usize];
    for e in &edges {
        nbr[fill[e.i as usize] as usize] = (e.j, e.shift);
        fill[e.i as usize] += 1;
        nbr[fill[e.j as usize] as usize] = (e.i, [-e.shift[0], -e.shift[1], -e.shift[2]]);
        fill[e.j as usize] += 1;
    }
    for i in 0..n {
        nbr[nbr_start[i] as usize..nbr_start[i + 1] as usize].sort_unstable();
    }
    Ok(PeriodicDelaunay {
        n,
        lx,
        ly,
        lz,
        zmin,
        gap,
        tets,
        adjacent,
        edges,
        nbr_start,
        nbr,
        margin,
        rounds,
    })
}

/// Pairs every face with exactly one other: the adjacency, or why the complex is not closed.
pub(crate) fn pair_faces(tets: &[[Image; 4]]) -> Result<Vec<[(u32, Offset); 4]>, String> {
    let mut open: HashMap<[Image; 3], (u32, usize, Offset)> =
        HashMap::with_capacity(tets.len() * 2);
    let mut adj = vec![[(u32::MAX, [0i32; 3]); 4]; tets.len()];
    for (t, v) in tets.iter().enumerate() {
        for k in 0..4 {
            let (fv, tr) = normalise(FACE[k].map(|m| v[m]));
            let key = sorted(fv);
            match open.remove(&key) {
                None => {
                    open.insert(key, (t as u32, k, tr));
                }
                Some((u, ku, tru)) => {
                    if adj[u as usize][ku].0 != u32::MAX || adj[t][k].0 != u32::MAX {
                        return Err(format!("face {key:?} in more than two tetrahedra"));
                    }
                    // A point y of u's frame is y - tru + tr in t's frame.
                    let s = [0, 1, 2].map(|d| tru[d] - tr[d]);
                    adj[t][k] = (u, s);
                    adj[u as usize][ku] = (t as u32, [-s[0], -s[1], -s[2]]);
                }
            }
        }
    }
    if let Some((key, (t, _, _))) = open.iter().next() {
        return Err(format!(
            "face {key:?} of tetrahedron {t} is not shared by two tetrahedra ({} open)",
            open.len()
        ));
    }
    Ok(adj)
}
