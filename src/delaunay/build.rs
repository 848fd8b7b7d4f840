//! Construction: input checks, the image cloud, Bowyer–Watson, extraction, certification, output.
//!
//! Why a cloud and not a CGAL-style periodic triangulation on the torus: the cloud needs no multi-sheet
//! covering or offset bookkeeping during insertion (the Bowyer–Watson core is the plain Euclidean one),
//! and its correctness is certified after the fact (every extracted tetrahedron's circumsphere lies in
//! the region where the cloud equals the infinite periodic set, and every face is shared by exactly two
//! extracted tetrahedra). The price is the images in the margin: about `(1 + 2m/lx)(1 + 2m/ly)
//! (1 + 2m/lz)` times the points, 1.3x to 4x for the boxes of the model.

use super::adjacency::{Quads, Rows};
use super::bowyer_watson::{hilbert_index, CloudTriangulation};
use super::expansion as ex;
use super::fxhash::FxHashMap;
use super::grid::Grid;
use super::predicates::{key_cmp, Frame, Image, MAX_OFFSET};
use super::{DelaunayError, Edge, Offset, Options, PeriodicDelaunay, FACE};
use crate::geometry::{PeriodicBox, Vec3};

const U: f64 = f64::EPSILON * 0.5;
const MAX_ROUNDS: usize = 8;
/// Largest accepted box length, gap and |coordinate| (see `in_range`).
pub(crate) const MAX_COORD: f64 = 1e50;
/// Smallest accepted non-zero |coordinate|, box length and gap: 2^-150 (see `in_range`).
pub(crate) const MIN_COORD: f64 = 7.006492321624085e-46;

/// Whether a coordinate (or length) is in the range where the exact predicates are exact: 0, or
/// `2^-150 <= |x| <= 1e50`. Above, the degree-5 insphere terms could overflow. Below, expansion
/// arithmetic could underflow: every input is then a multiple of `2^-202` (its ulp), so every
/// product of five differences is a multiple of `2^-1010`, representable, and the error-free
/// transformations stay exact even in the subnormal range.
pub(crate) fn in_range(x: f64) -> bool {
    x == 0.0 || (x.abs() >= MIN_COORD && x.abs() <= MAX_COORD)
}

/// Checks the input and returns `(zmin, zmax)`.
pub(crate) fn check_input(
    points: &[Vec3],
    pbox: PeriodicBox,
    options: &Options,
) -> Result<(f64, f64), DelaunayError> {
    let (lx, ly) = (pbox.lx, pbox.ly);
    // Magnitudes are bounded so that no exact predicate can overflow (insphere is of degree 5 in
    // coordinate differences; 1e50^5 is far below f64::MAX).
    if !(lx.is_finite() && ly.is_finite() && lx > 0.0 && ly > 0.0 && in_range(lx) && in_range(ly)) {
        return Err(DelaunayError::InvalidBox { lx, ly });
    }
    if !(options.gap.is_finite() && options.gap > 0.0 && in_range(options.gap)) {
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
        if !p.iter().all(|&c| in_range(c)) {
            return Err(DelaunayError::OutOfRange { index, point: *p });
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
    let rel = |p: Image| f.rel_f64(p, v[0]);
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

/// Whether a floating-point volume sum equals the torus volume, to a relative `1e-9` (false on NaN).
/// The sum of `T` rounded volumes is off by about `T u` relative; a missing or doubled tetrahedron
/// changes it by its own volume, which this catches unless that volume is below `1e-9` of the box
/// (the exact face pairing catches every case).
pub(crate) fn volume_matches(vol: f64, want: f64) -> bool {
    (vol - want).abs() <= 1e-9 * want
}

/// Signed volume `det[b-a, c-a, d-a] / 6` in floating point.
pub(crate) fn volume(f: &Frame, v: [Image; 4]) -> f64 {
    let rel = |p: Image| f.rel_f64(p, v[0]);
    let (u, w1, w2) = (rel(v[1]), rel(v[2]), rel(v[3]));
    (u[0] * (w1[1] * w2[2] - w1[2] * w2[1]) - u[1] * (w1[0] * w2[2] - w1[2] * w2[0])
        + u[2] * (w1[0] * w2[1] - w1[1] * w2[0]))
        / 6.0
}

/// Outcome of one cloud build: certified tetrahedra (robust orientation), or the margins needed.
enum Round {
    /// Certified tetrahedra (robust orientation) and the adjacency read off the cloud where the
    /// neighbour is itself a translate of a certified tetrahedron (unset entries are `u32::MAX`).
    /// The third part marks, per tetrahedron and face (bit k), the entries whose reverse is set too:
    /// the neighbour is itself the representative of its class, so both sides are read off one face
    /// of the cloud.
    Certified(Vec<[Image; 4]>, Quads, Vec<u8>),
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
    // (One more image in x and y: the z images are sheared by less than a period.)
    let kmax = [0, 1, 2].map(|k| (m[k] / f.len[k]).ceil() as i32 + 1 + (k < 2) as i32);
    if let Some(k) = kmax.iter().position(|&x| !(0..=MAX_OFFSET).contains(&x)) {
        return Err(DelaunayError::Failed {
            reason: format!(
                "the image cloud would need images {} periods away along axis {k} (at most \
                 {MAX_OFFSET}): the box is too small for the points' spacing (margin {:?}, box {:?})",
                kmax[k], m, f.len
            ),
        });
    }
    let kmax = kmax.map(|x| x as i8);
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
    fr.base.to_mut().truncate(n);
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
        fr.base.to_mut().push([0, 1, 2].map(|k| c[k] + s * d[k]));
    }
    let mut sup: Vec<Image> = (0..4).map(|i| ((n + i) as u32, [0, 0, 0])).collect();
    if fr.orient3d([sup[0], sup[1], sup[2], sup[3]]) < 0 {
        sup.swap(0, 1);
    }
    pts.extend(sup);
    let mut tri = CloudTriangulation::new(pts, &fr);
    // About 6 tetrahedra per point (5.97-5.99 for the perturbed lattices of 10^3-10^5 nodes, 6.5-6.8
    // for random points): room for that many at once, then in steps of an eighth.
    tri.reserve(6 * np);
    for p in 0..np as u32 {
        if !tri.insert(&fr, p) {
            return Err(DelaunayError::Failed {
                reason: format!("could not locate cloud point {p}"),
            });
        }
    }
    tri.done_inserting();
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
    // The tetrahedra whose circumcentre may lie in the fundamental cell, and the largest error bound of
    // their circumspheres. Only their indices are kept (the circumspheres are computed again below, the
    // same values): a list of the spheres, with room for every cloud tetrahedron, was ~490 bytes per
    // node at 10^5 nodes, the construction's memory peak.
    let circumsphere_of =
        |t: usize| circumsphere(&fr, tri.verts[t].map(|x| tri.points[x as usize]));
    let mut cand: Vec<u32> = Vec::new();
    let mut max_err = 0.0f64;
    for t in 0..tri.verts.len() {
        if !tri.alive[t] {
            continue;
        }
        let (cc, _, err) = circumsphere_of(t);
        if (0..3).all(|k| cc[k] >= cell_lo[k] - err && cc[k] < cell_hi[k] + err) {
            cand.push(t as u32);
            max_err = max_err.max(err);
        }
    }
    // A tetrahedron's translates can pass the test above only if its circumcentre lies within
    // `err + 2 max_err` of the cell's boundary (a translate's true circumcentre is then more than
    // `2 max_err` outside, its computed one more than `max_err`): only those go through the map that
    // keeps one of each class. The others are classes of their own, and the faces between them and
    // translates of other classes are paired by `complete_adjacency`.
    let mut seen: FxHashMap<[Image; 4], u32> = FxHashMap::default();
    let mut out = Vec::with_capacity(cand.len());
    // For each cloud tetrahedron that is a translate of an extracted one: (class, translation).
    let mut class = vec![(u32::MAX, [0i8; 3]); tri.verts.len()];
    let mut rep: Vec<(u32, Offset)> = Vec::with_capacity(cand.len());
    for &t in &cand {
        let (cc, r, err) = circumsphere_of(t as usize);
        let v = tri.verts[t as usize].map(|x| tri.points[x as usize]);
        if v.iter().any(|x| x.0 as usize >= n) {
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
        let (nv, tr) = normalise(v);
        let next = out.len() as u32;
        let band = err + 2.0 * max_err;
        let c = if (0..3).any(|k| cc[k] - band <= cell_lo[k] || cc[k] + band >= cell_hi[k]) {
            *seen.entry(sorted(nv)).or_insert(next)
        } else {
            next
        };
        if c == next {
            out.push(nv);
            rep.push((t, tr));
        }
        class[t as usize] = (c, tr);
    }
    if grow {
        let mut m2 = [0, 1, 2].map(|k| m[k].max(1.1 * need[k] + 0.1 * spacing));
        if m2 == m {
            m2 = m.map(|x| 1.5 * x);
        }
        return Ok(Round::Grow(m2));
    }
    // Adjacency from the cloud where the neighbour is a translate of a certified tetrahedron: then it
    // is the true neighbour (the tetrahedron on the other side of a face is unique). Near the
    // cloud's edge a neighbour may be an artefact of the finite cloud; those faces are paired later.
    // The candidates are done with (at 10^5 nodes 48 bytes per node at the construction's peak), and
    // the adjacency is made compact from the start (`Quads`: 20 bytes per tetrahedron, not 32).
    drop(cand);
    let mut adj = Quads::filled(out.len(), (u32::MAX, [0i8; 3]));
    let mut paired = vec![0u8; out.len()];
    for (c, &(t, tr)) in rep.iter().enumerate() {
        for k in 0..4 {
            if paired[c] & (1 << k) != 0 {
                continue;
            }
            let u = tri.nbr[t as usize][k];
            if u == super::bowyer_watson::NONE {
                continue;
            }
            let found = if class[u as usize].0 != u32::MAX {
                Some(class[u as usize])
            } else {
                let v = tri.verts[u as usize].map(|x| tri.points[x as usize]);
                let (nv, tru) = normalise(v);
                seen.get(&sorted(nv)).map(|&cu| (cu, tru))
            };
            if let Some((cu, tru)) = found {
                let sh = [0, 1, 2].map(|d| tr[d] - tru[d]);
                adj.set(c, k, (cu, sh));
                if rep[cu as usize].0 == u {
                    // The neighbour is its class's representative (same vertex order): the reverse
                    // entry is the face of `u` towards `t`.
                    let Some(m) = tri.nbr[u as usize].iter().position(|&x| x == t) else {
                        return Err(DelaunayError::Failed {
                            reason: format!("cloud adjacency of {t} and {u} is not symmetric"),
                        });
                    };
                    adj.set(cu as usize, m, (c as u32, sh.map(|x| -x)));
                    paired[c] |= 1 << k;
                    paired[cu as usize] |= 1 << m;
                }
            }
        }
    }
    Ok(Round::Certified(out, adj, paired))
}

/// Completes a partial adjacency: each known entry not marked `paired` (bit k of `paired[c]`: set
/// with its reverse from one cloud face) fills its reverse (and must agree with it, and the two
/// tetrahedra must share the face), the faces still open are paired through a hash of their
/// normalised vertices. Errors on a face that stays open or is claimed twice.
fn complete_adjacency(tets: &[[Image; 4]], adj: &mut Quads, paired: &[u8]) -> Result<(), String> {
    const OPEN: u32 = u32::MAX;
    for c in 0..tets.len() {
        for (k, face_k) in FACE.iter().enumerate() {
            let (cu, s) = adj.get(c, k);
            if cu == OPEN || paired[c] & (1 << k) != 0 {
                continue;
            }
            // Face of c opposite k, in cu's frame.
            let face = face_k.map(|m| {
                let (nd, o) = tets[c][m];
                (nd, [o[0] - s[0], o[1] - s[1], o[2] - s[2]])
            });
            let w = &tets[cu as usize];
            let mut outside = usize::MAX;
            let mut count = 0;
            for (m, x) in w.iter().enumerate() {
                if !face.contains(x) {
                    outside = m;
                    count += 1;
                }
            }
            if count != 1 {
                return Err(format!(
                    "tetrahedra {c} and {cu} do not share face {k} of {c}"
                ));
            }
            let back = (c as u32, [-s[0], -s[1], -s[2]]);
            let slot = adj.get(cu as usize, outside);
            if slot.0 == OPEN {
                adj.set(cu as usize, outside, back);
            } else if slot != back {
                return Err(format!("face {k} of tetrahedron {c} has two neighbours"));
            }
        }
    }
    let mut open: FxHashMap<[Image; 3], (u32, usize, Offset)> = FxHashMap::default();
    for (t, v) in tets.iter().enumerate() {
        for (k, face_k) in FACE.iter().enumerate() {
            if adj.tet(t, k) != OPEN {
                continue;
            }
            let (fv, tr) = normalise(face_k.map(|m| v[m]));
            let key = sorted(fv);
            match open.remove(&key) {
                None => {
                    open.insert(key, (t as u32, k, tr));
                }
                Some((u, ku, tru)) => {
                    let s = [0, 1, 2].map(|d| tru[d] - tr[d]);
                    adj.set(t, k, (u, s));
                    adj.set(u as usize, ku, (t as u32, [-s[0], -s[1], -s[2]]));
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
    Ok(())
}

pub(crate) fn build(
    points: &[Vec3],
    pbox: PeriodicBox,
    options: &Options,
) -> Result<PeriodicDelaunay, DelaunayError> {
    let (zmin, zmax) = check_input(points, pbox, options)?;
    let n = points.len();
    let (lz, gap) = match options.lz {
        Some(l) if l.is_finite() && l > zmax - zmin => (l, l - (zmax - zmin)),
        _ => ((zmax - zmin) + options.gap, options.gap),
    };
    let f = Frame {
        base: points.to_vec().into(),
        len: [pbox.lx, pbox.ly, lz],
        shear: super::shear_of(pbox.lx, pbox.ly),
    };
    let spacing = (pbox.lx * pbox.ly * lz / n as f64).cbrt();
    // Initial margin: the largest circumradii are those of the tetrahedra across the gap (about
    // gap / 2); certification measured needs of 1.4 to 2 spacings (xy) and 0.4 to 1.7 (z) for
    // uniform points and the lattice. Clustered points may need a second round.
    let mxy = 0.5 * gap + 1.0 * spacing;
    let mut m = [mxy, mxy, 1.8 * spacing];
    let lmax = pbox.lx.max(pbox.ly).max(lz);
    for round in 1..=MAX_ROUNDS {
        match cloud_round(&f, n, zmin, m, spacing)? {
            Round::Grow(m2) => {
                if m2.iter().any(|&x| x > 3.0 * lmax + 4.0 * spacing) {
                    break;
                }
                m = m2;
            }
            Round::Certified(tets, adj, paired) => {
                match finish(&f, n, zmin, gap, tets, adj, &paired, m, round) {
                    // An open face: a periodic tetrahedron whose circumsphere leaves the cloud
                    // region is missing. Grow the margin and rebuild.
                    Err(DelaunayError::Failed { .. }) if round < MAX_ROUNDS => {
                        m = m.map(|x| 1.5 * x)
                    }
                    r => return r,
                }
            }
        }
    }
    Err(DelaunayError::Failed {
        reason: format!("margin did not converge (last {m:?})"),
    })
}

/// Checks the tie-break condition, orients for output, pairs faces and builds the edge and neighbour
/// arrays.
#[allow(clippy::too_many_arguments)]
fn finish(
    f: &Frame,
    n: usize,
    zmin: f64,
    gap: f64,
    tets: Vec<[Image; 4]>,
    mut adj: Quads,
    paired: &[u8],
    margin: [f64; 3],
    rounds: usize,
) -> Result<PeriodicDelaunay, DelaunayError> {
    let [lx, ly, lz] = f.len;
    let min_period = lx.min(ly).min(lz);
    // Tie-break condition: the perturbation compares two images of one node (by offset) only when an
    // exactly cospherical set of five or more points holds two images of one node. Such a set is the
    // circumsphere of some final tetrahedron, whose diameter is then at least the smallest period, or
    // which itself holds two images of a node. Those tetrahedra are checked exactly; any other decided
    // every tie by node index alone.
    let grid = Grid::new(&f.base[..n]);
    for v in &tets {
        let repeated = (0..4).any(|i| (i + 1..4).any(|j| v[i].0 == v[j].0));
        let (c, r, err) = circumsphere(f, *v);
        if !repeated && 2.0 * (r + err) < min_period {
            continue;
        }
        let rr = r + 2.0 * err + 1e-9 * (r + 1.0);
        let mut on: Vec<Image> = v.to_vec();
        grid.for_each_near(
            f,
            c,
            rr,
            |im| {
                if !v.contains(&im) && f.insphere([v[0], v[1], v[2], v[3], im]) == 0 {
                    on.push(im);
                }
                Ok(())
            },
            |o| DelaunayError::Failed {
                reason: format!(
                    "the circumsphere of tetrahedron {v:?} reaches images at offset {o:?}, beyond \
                     what an image can hold"
                ),
            },
        )?;
        if on.len() > 4 {
            for i in 0..on.len() {
                if on[i + 1..].iter().any(|q| q.0 == on[i].0) {
                    return Err(DelaunayError::BoxTooSmall {
                        node: on[i].0,
                        diameter: 2.0 * r,
                        min_period,
                    });
                }
            }
        }
    }
    // Completeness, exactly: every face shared by exactly two certified tetrahedra.
    complete_adjacency(&tets, &mut adj, paired)
        .map_err(|reason| DelaunayError::Failed { reason })?;
    // Output orientation: det[b-a, c-a, d-a] > 0, i.e. robust's orient3d < 0: swap two vertices.
    // In place (not a second adjacency beside the first).
    for t in 0..adj.len() {
        adj.swap_entries(t, 0, 1);
    }
    let adjacent = adj;
    let tets: Vec<[Image; 4]> = tets.into_iter().map(|v| [v[1], v[0], v[2], v[3]]).collect();
    // No flat or inverted tetrahedron (Bowyer–Watson guarantees it; checked exactly, it is cheap).
    if let Some(v) = tets
        .iter()
        .find(|v| f.orient3d([v[1], v[0], v[2], v[3]]) <= 0)
    {
        return Err(DelaunayError::Failed {
            reason: format!("tetrahedron {v:?} is not positively oriented"),
        });
    }
    let vol: f64 = tets.iter().map(|&v| volume(f, v)).sum();
    let want = lx * ly * lz;
    if !volume_matches(vol, want) {
        return Err(DelaunayError::Failed {
            reason: format!("volumes sum to {vol}, box volume {want}"),
        });
    }
    let edges = edge_list(&tets);
    Ok(PeriodicDelaunay {
        n,
        lx,
        ly,
        lz,
        zmin,
        gap,
        positions: f.base[..n].to_vec(),
        shear: f.shear,
        tets: super::adjacency::Quads::from_rows(tets),
        adjacent,
        edges,
        nbr: std::sync::OnceLock::new(),
        margin,
        rounds,
    })
}

/// The edge list and the CSR neighbour lists of a set of tetrahedra.
/// The CSR neighbour lists of an edge list.
pub(crate) fn neighbours_from_edges(n: usize, edges: &[Edge]) -> (Vec<u32>, Vec<Image>) {
    let mut count = vec![0u32; n + 1];
    for e in edges {
        count[e.i as usize] += 1;
        count[e.j as usize] += 1;
    }
    let mut nbr_start = vec![0u32; n + 1];
    for i in 0..n {
        nbr_start[i + 1] = nbr_start[i] + count[i];
    }
    let mut fill = nbr_start.clone();
    let mut nbr = vec![(0u32, [0i8; 3]); nbr_start[n] as usize];
    for e in edges {
        nbr[fill[e.i as usize] as usize] = (e.j, e.shift);
        fill[e.i as usize] += 1;
        nbr[fill[e.j as usize] as usize] = (e.i, [-e.shift[0], -e.shift[1], -e.shift[2]]);
        fill[e.j as usize] += 1;
    }
    for i in 0..n {
        nbr[nbr_start[i] as usize..nbr_start[i + 1] as usize].sort_unstable();
    }
    (nbr_start, nbr)
}

/// Pairs every face with exactly one other: the adjacency, or why the complex is not closed.
pub(crate) fn pair_faces<T: Rows + ?Sized>(tets: &T) -> Result<Vec<[(u32, Offset); 4]>, String> {
    let mut open: FxHashMap<[Image; 3], (u32, usize, Offset)> = FxHashMap::default();
    open.reserve(tets.count() * 2);
    let mut adj = vec![[(u32::MAX, [0i8; 3]); 4]; tets.count()];
    for (t, v) in (0..tets.count()).map(|t| (t, tets.at(t))) {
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

/// The sorted, deduplicated canonical edges of the tetrahedra: bucketed by their first node (a counting
/// sort), then each node's few keys (the other node and the packed shift, whose integer order is the
/// order of `Edge`) sorted and deduplicated. Several times faster than sorting all `6 T` edges at once.
pub(crate) fn edge_list<T: Rows + ?Sized>(tets: &T) -> Vec<Edge> {
    let rows = || (0..tets.count()).map(|t| tets.at(t));
    let n = rows()
        .flat_map(|v| v.into_iter().map(|x| x.0))
        .max()
        .map_or(0, |m| m as usize + 1);
    let mut start = vec![0u32; n + 1];
    for v in rows() {
        for i in 0..4 {
            for j in i + 1..4 {
                start[Edge::between(v[i], v[j]).i as usize + 1] += 1;
            }
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut keys = vec![0u64; start[n] as usize];
    // A shift's three bytes, each biased by 128 so that the packed order is the signed order.
    let pack = |s: Offset| {
        s.iter()
            .fold(0u64, |a, &x| a << 8 | u64::from((x as u8) ^ 0x80))
    };
    for v in rows() {
        for i in 0..4 {
            for j in i + 1..4 {
                let e = Edge::between(v[i], v[j]);
                let slot = &mut fill[e.i as usize];
                keys[*slot as usize] = (e.j as u64) << 32 | pack(e.shift);
                *slot += 1;
            }
        }
    }
    let unpack = |k: u64, p: u32| (((k >> p) as u8) ^ 0x80) as i8;
    // Sorted and counted first, so that the list has room for its edges only (it is patched in place
    // from then on, and keeps its room).
    let mut count = 0;
    for i in 0..n {
        let bucket = &mut keys[start[i] as usize..start[i + 1] as usize];
        bucket.sort_unstable();
        count += bucket.len() - bucket.windows(2).filter(|w| w[0] == w[1]).count();
    }
    let mut edges = Vec::with_capacity(count);
    for i in 0..n {
        let bucket = &keys[start[i] as usize..start[i + 1] as usize];
        let mut last = u64::MAX;
        for &k in bucket.iter() {
            if k != last {
                edges.push(Edge {
                    i: i as u32,
                    j: (k >> 32) as u32,
                    shift: [unpack(k, 16), unpack(k, 8), unpack(k, 0)],
                });
                last = k;
            }
        }
    }
    edges
}
