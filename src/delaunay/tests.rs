use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub(crate) fn random_points(n: usize, seed: u64) -> (Vec<Vec3>, PeriodicBox) {
    let l = (4.0 * n as f64).cbrt();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pts = (0..n)
        .map(|_| {
            [
                rng.random_range(0.0..l),
                rng.random_range(0.0..l),
                rng.random_range(0.0..l / 4.0),
            ]
        })
        .collect();
    (pts, PeriodicBox::new(l, l))
}

pub(crate) const DZ: f64 = 0.738431690356779;

/// The model's lattice [nx, ny, nz, ng], x wrapped into [0, lx).
pub(crate) fn lattice(
    nx: usize,
    ny: usize,
    nz: usize,
    ng: usize,
) -> (Vec<Vec3>, PeriodicBox, Vec<[usize; 3]>) {
    let b = PeriodicBox::new(nx as f64, 3f64.sqrt() / 2.0 * ny as f64);
    let mut pts = Vec::new();
    let mut ijk = Vec::new();
    for k in 0..nz + 2 * ng {
        for j in 0..ny {
            for i in 0..nx {
                let x = i as f64 + ((j % 2) + (k % 2)) as f64 / 2.0;
                let p = [x, j as f64 * 3f64.sqrt() / 2.0, k as f64 * DZ];
                let (w, _) = b.wrap(p);
                pts.push(w);
                ijk.push([i, j, k]);
            }
        }
    }
    (pts, b, ijk)
}

// ---------------------------------------------------------------------------------------------
// Exact predicates.

use super::predicates::Frame;

fn rc(p: [f64; 3]) -> robust::Coord3D<f64> {
    robust::Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}
fn sg(x: f64) -> i32 {
    (x > 0.0) as i32 - (x < 0.0) as i32
}

/// Points on a dyadic grid in a box of period 16: every image coordinate is exactly representable, so
/// robust on the rounded image coordinates is exact and must agree with the offset predicates.
#[test]
fn exact_predicates_agree_with_robust_on_representable_images() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 40;
    // Coarse grid (multiples of 1/4 in [0, 4)) makes exact degeneracies frequent.
    for (grid, span) in [(0.25, 4.0), (1.0 / 1024.0, 16.0)] {
        let cells = (span / grid) as u32;
        let base: Vec<Vec3> = (0..n)
            .map(|_| [0, 1, 2].map(|_| rng.random_range(0..cells) as f64 * grid))
            .collect();
        let f = Frame {
            base: base.into(),
            len: [16.0, 16.0, 16.0],
            shear: [0.0, 0.0],
        };
        let mut zeros = (0, 0);
        for _ in 0..4000 {
            let pick = |rng: &mut ChaCha8Rng| -> Image {
                (
                    rng.random_range(0..n as u32),
                    [0, 1, 2].map(|_| rng.random_range(-1..=1)),
                )
            };
            let p: [Image; 5] = [0; 5].map(|_| pick(&mut rng));
            let c = p.map(|q| f.coord(q));
            let o_ref = sg(robust::orient3d(rc(c[0]), rc(c[1]), rc(c[2]), rc(c[3])));
            let o4 = [p[0], p[1], p[2], p[3]];
            assert_eq!(f.orient3d(o4), o_ref, "{p:?}");
            assert_eq!(f.orient3d_exact(o4), o_ref, "{p:?}");
            let i_ref = sg(robust::insphere(
                rc(c[0]),
                rc(c[1]),
                rc(c[2]),
                rc(c[3]),
                rc(c[4]),
            ));
            assert_eq!(f.insphere(p), i_ref, "{p:?}");
            assert_eq!(f.insphere_exact(p, None), i_ref, "{p:?}");
            zeros.0 += (o_ref == 0) as usize;
            zeros.1 += (i_ref == 0) as usize;
        }
        if grid == 0.25 {
            assert!(
                zeros.0 > 20 && zeros.1 > 20,
                "degenerate cases exercised: {zeros:?}"
            );
        }
    }
}

/// General doubles and non-representable periods: the filtered predicates agree with pure expansion
/// arithmetic, and a common translation by whole periods never changes a sign.
#[test]
fn exact_predicates_are_translation_invariant() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let (pts, b) = random_points(50, 3);
    let (lat, lb, _) = lattice(8, 10, 2, 1);
    for (base, len) in [
        (pts, [b.lx, b.ly, 7.3]),
        (lat, [lb.lx, lb.ly, 3.0 * DZ + 3.0]),
    ] {
        let n = base.len() as u32;
        // A sheared closure too: its exact path adds the z offset's shear to x and y.
        let f = Frame {
            base: base.into(),
            len,
            shear: [0.375 * len[0], 0.21875 * len[1]],
        };
        let mut zeros = 0;
        for it in 0..3000 {
            let o0: [i8; 3] = [0, 1, 2].map(|_| rng.random_range(-1..=1));
            let mut p: [Image; 5] = [0; 5].map(|_| {
                (
                    rng.random_range(0..n),
                    [0, 1, 2].map(|k| o0[k] + rng.random_range(0..=1)),
                )
            });
            if it % 2 == 0 {
                // Near-degenerate: a point close to another's image.
                p[4] = (p[0].0, p[0].1);
                p[4].0 = (p[4].0 + 1) % n;
            }
            let t: [i8; 3] = [0, 1, 2].map(|_| rng.random_range(-3..=3));
            let q = p.map(|(m, o)| (m, [o[0] + t[0], o[1] + t[1], o[2] + t[2]]));
            let o4 = |p: &[Image; 5]| [p[0], p[1], p[2], p[3]];
            let s = f.orient3d(o4(&p));
            assert_eq!(s, f.orient3d_exact(o4(&p)));
            assert_eq!(s, f.orient3d(o4(&q)));
            assert_eq!(s, f.orient3d_exact(o4(&q)));
            let s = f.insphere(p);
            assert_eq!(s, f.insphere_exact(p, None));
            assert_eq!(s, f.insphere(q));
            assert_eq!(s, f.insphere_exact(q, None));
            assert_eq!(f.insphere_sos(p), f.insphere_sos(q));
            zeros += (s == 0) as usize;
        }
        eprintln!("exactly cospherical quintuples met: {zeros}");
    }
}

/// The semi-static filters of `Frame::insphere` / `Frame::orient3d` never certify a wrong sign:
/// against the expansion arithmetic alone, on (1) exactly cospherical / coplanar images spread over
/// periodic offsets (value 0: no sign may be claimed), (2) those with one base coordinate moved by a
/// few ulps (the sign is the perturbation's, far below the rounding of the differences), (3) points
/// placed on the rounded circumsphere / plane of others, with large offsets, non-representable
/// periods and a shear (the sign decided by the roundings), and (4) random quintuples.
#[test]
fn semi_static_filters_never_certify_a_wrong_sign() {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let ulps = |x: f64, k: i64| f64::from_bits((x.to_bits() as i64 + k) as u64);
    // Zeros met, zeros refused, signs certified, quintuples tested; orient3d certified.
    let mut seen = [0usize; 5];
    let check5 = |f: &Frame, p: [Image; 5], seen: &mut [usize; 5]| {
        let exact = f.insphere_exact(p, None);
        let fast = f.insphere_semi_static(p);
        if let Some(s) = fast {
            assert_eq!(s, exact, "insphere {p:?}");
            seen[2] += 1;
        }
        if exact == 0 {
            seen[0] += 1;
            assert_eq!(fast, None, "insphere {p:?}");
            seen[1] += 1;
        }
        assert_eq!(f.insphere(p), exact, "{p:?}");
        seen[3] += 1;
        let q = [p[0], p[1], p[2], p[3]];
        let exact = f.orient3d_exact(q);
        let fast = f.orient3d_semi_static(q);
        if let Some(s) = fast {
            assert_eq!(s, exact, "orient3d {q:?}");
            seen[4] += 1;
        }
        if exact == 0 {
            assert_eq!(fast, None, "orient3d {q:?}");
        }
        assert_eq!(f.orient3d(q), exact, "{q:?}");
    };

    // (1), (2): integer points on the sphere of radius 5 (and on planes through it), every image
    // given a random offset and its base the point minus that offset's translation (integers: the
    // image is exactly the point), in a box with an integer shear.
    let sp = sphere_points();
    for shear in [[0.0, 0.0], [5.0, -3.0]] {
        let len = [16.0, 16.0, 16.0];
        for _ in 0..400 {
            let mut idx: Vec<usize> = (0..sp.len()).collect();
            for i in 0..5 {
                let j = rng.random_range(i..idx.len());
                idx.swap(i, j);
            }
            let c = [0, 1, 2].map(|_| rng.random_range(-40..=40) as f64);
            let mut base = Vec::new();
            let mut p = [(0u32, [0i8; 3]); 5];
            for (i, q) in p.iter_mut().enumerate() {
                let o: [i8; 3] = [0, 1, 2].map(|_| rng.random_range(-15..=15));
                let x = sp[idx[i]];
                let t = [
                    o[0] as f64 * len[0] + o[2] as f64 * shear[0],
                    o[1] as f64 * len[1] + o[2] as f64 * shear[1],
                    o[2] as f64 * len[2],
                ];
                base.push([0, 1, 2].map(|k| x[k] + c[k] - t[k]));
                *q = (i as u32, o);
            }
            // A plane through four of them: the fourth replaced by an affine combination.
            let mut f = Frame {
                base: base.clone().into(),
                len,
                shear,
            };
            assert_eq!(f.insphere_exact(p, None), 0);
            check5(&f, p, &mut seen);
            let planar = {
                let (a, b, c3) = (f.coord(p[0]), f.coord(p[1]), f.coord(p[2]));
                let t = f.translation(p[3].1.map(i32::from));
                [0, 1, 2].map(|k| a[k] + 2.0 * (b[k] - a[k]) - 3.0 * (c3[k] - a[k]) - t[k])
            };
            f.base.to_mut()[3] = planar;
            assert_eq!(f.orient3d_exact([p[0], p[1], p[2], p[3]]), 0);
            check5(&f, p, &mut seen);
            // A few ulps off.
            f.base = base.into();
            let (i, k, by) = (
                rng.random_range(0..5),
                rng.random_range(0..3),
                rng.random_range(1..=4) * if rng.random_bool(0.5) { 1 } else { -1 },
            );
            let x = f.base[i][k];
            f.base.to_mut()[i][k] = ulps(x, by);
            check5(&f, p, &mut seen);
        }
    }
    assert!(seen[0] >= 800 && seen[1] == seen[0], "{seen:?}");

    // (3), (4): general doubles, non-representable periods and shear, large offsets.
    let len = [10.1, 9.7, 7.3];
    let shear = [3.3, -1.7];
    let n = 60;
    let base: Vec<Vec3> = (0..n)
        .map(|_| [0, 1, 2].map(|k| rng.random_range(0.0..len[k])))
        .collect();
    let mut f = Frame {
        base: base.into(),
        len,
        shear,
    };
    let before = seen;
    for it in 0..20000 {
        let o = |rng: &mut ChaCha8Rng| -> [i8; 3] { [0, 1, 2].map(|_| rng.random_range(-15..=15)) };
        let mut p: [Image; 5] = [0; 5].map(|_| (rng.random_range(0..n as u32 - 1), o(&mut rng)));
        if it % 4 != 0 {
            // The last point placed on the rounded circumsphere (or, one time in two, the plane of
            // the first three), as the image of node n - 1 with a random offset.
            let c = p.map(|q| f.coord(q));
            let d = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
            let target = if it % 2 == 0 {
                let (u, v) = (d(c[1], c[0]), d(c[2], c[0]));
                let (s, t) = (rng.random_range(-1.0..2.0), rng.random_range(-1.0..2.0));
                [0, 1, 2].map(|k| c[0][k] + s * u[k] + t * v[k])
            } else {
                // Circumcentre x of c0..c3: 2 (ci - c0) . x = |ci|^2 - |c0|^2, by Cramer's rule.
                let r = [1, 2, 3].map(|i| d(c[i], c[0]).map(|x| 2.0 * x));
                let n2 = |a: [f64; 3]| a[0] * a[0] + a[1] * a[1] + a[2] * a[2];
                let rhs = [1, 2, 3].map(|i| n2(c[i]) - n2(c[0]));
                let det3 = |a: [f64; 3], b: [f64; 3], c: [f64; 3]| {
                    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                        + a[2] * (b[0] * c[1] - b[1] * c[0])
                };
                let col = |k: usize| [r[0][k], r[1][k], r[2][k]];
                let dt = det3(col(0), col(1), col(2));
                let x = [
                    det3(rhs, col(1), col(2)) / dt,
                    det3(col(0), rhs, col(2)) / dt,
                    det3(col(0), col(1), rhs) / dt,
                ];
                let rad = n2(d(c[0], x)).sqrt();
                let w = [0, 1, 2].map(|_| rng.random_range(-1.0..1.0));
                let wn = n2(w).sqrt();
                [0, 1, 2].map(|k| x[k] + rad * w[k] / wn)
            };
            // Moved off by a random amount from 1e-3 to 1e-15 of the box: certified, or refused,
            // near the filters' limits.
            let off = 10f64.powf(-rng.random_range(3.0..15.0));
            let target = target.map(|x| x + off * rng.random_range(-10.0..10.0));
            if !target.iter().all(|x| x.is_finite() && x.abs() < 1e3) {
                continue;
            }
            let oe = o(&mut rng);
            let t = f.translation(oe.map(i32::from));
            f.base.to_mut()[n - 1] = [0, 1, 2].map(|k| target[k] - t[k]);
            let last = if it % 2 == 0 { 3 } else { 4 };
            p[last] = (n as u32 - 1, oe);
        }
        check5(&f, p, &mut seen);
    }
    // (5) A rectangle of images, exactly concyclic and coplanar (insphere 0 with any fifth point,
    // orient3d 0): nodes A and B with B - A = (ly, -lx, h) / 64 (exact: A on a 2^-30 grid, the periods
    // short dyadics), at offsets t and t + (1, 1, 0); the fifth point a general double at any offset,
    // so that every difference rounds and the rounded corners are no longer a rectangle. Then B
    // moved a few ulps (the exact value tiny, of the order of the differences' rounding).
    let (zeros, certified_before, certified4_before) = (seen[0], seen[2], seen[4]);
    let skipped = 20000 - (seen[3] - before[3]);
    let len = [10.125, 9.75, 7.3];
    let mut g = Frame {
        base: f.base.clone(),
        len,
        shear: [0.0, -1.7],
    };
    for it in 0..20000 {
        let grid = |x: f64| (x * 2f64.powi(30)).round() / 2f64.powi(30);
        let a = [0, 1, 2].map(|k| grid(rng.random_range(0.0..len[k])));
        let h = grid(rng.random_range(-1.0..1.0));
        let mut b = [a[0] + len[1] / 64.0, a[1] - len[0] / 64.0, a[2] + h];
        if it % 2 == 1 {
            let k = rng.random_range(0..3);
            b[k] = ulps(b[k], rng.random_range(-3..=3));
        }
        let base = g.base.to_mut();
        base[0] = a;
        base[1] = b;
        let t: [i8; 3] = [0, 1, 2].map(|_| rng.random_range(-14..=14));
        let u = [t[0] + 1, t[1] + 1, t[2]];
        let o: [i8; 3] = [0, 1, 2].map(|_| rng.random_range(-15..=15));
        let mut p: [Image; 5] = [
            (0, t),
            (1, t),
            (1, u),
            (0, u),
            (rng.random_range(2..n as u32), o),
        ];
        if it % 3 == 0 {
            p.swap(1, 2); // another order of the corners
        }
        check5(&g, p, &mut seen);
        // The far point first: orient3d on three corners and the far point.
        check5(&g, [p[4], p[0], p[1], p[2], p[3]], &mut seen);
    }
    assert!(seen[0] - zeros > 10000, "{seen:?}");

    // Of the near-degenerate quintuples (insphere: two thirds of the placed ones, orient3d: the
    // plane-placed third), a good share on either side of the filters' limits.
    let (certified, tested) = (certified_before - before[2], 20000 - skipped);
    let near = tested - 5000;
    assert!(
        certified > 5000 + near / 3 + near / 10 && certified + near / 10 < tested,
        "{seen:?} {before:?}"
    );
    let certified4 = certified4_before - before[4];
    assert!(
        certified4 > 5000 + 2 * near / 3 + near / 20 && certified4 + near / 20 < tested,
        "{seen:?} {before:?}"
    );
    eprintln!("semi-static filters: {seen:?} (zeros, zeros refused, certified, tested, orient3d certified)");
}

/// On the lattice, layers are exactly planar and rows exactly collinear in x, also across the x
/// boundary: a layer's points and their x images are coplanar, exactly, for every translate.
#[test]
fn lattice_degeneracies_are_exact_across_the_boundary() {
    let (pts, b, ijk) = lattice(8, 10, 2, 1);
    let f = Frame {
        base: pts.into(),
        len: [b.lx, b.ly, 10.0],
        shear: [0.0, 0.0],
    };
    let row: Vec<u32> = (0..ijk.len())
        .filter(|&i| ijk[i][1] == 0 && ijk[i][2] == 1)
        .map(|i| i as u32)
        .collect();
    let other: Vec<u32> = (0..ijk.len())
        .filter(|&i| ijk[i][1] == 3 && ijk[i][2] == 1)
        .map(|i| i as u32)
        .collect();
    for t in -2..=2 {
        for &a in &row {
            for &c in &other {
                // a, its x image, the last node of the row, a node of another row of the same layer.
                let p = [
                    (a, [t, 0, 0]),
                    (a, [t + 1, 0, 0]),
                    (row[7], [t, 0, 0]),
                    (c, [t, 0, 0]),
                ];
                assert_eq!(f.orient3d(p), 0);
                let p = [
                    (a, [t, 0, 0]),
                    (row[3], [t + 1, 0, 0]),
                    (c, [t, 0, 0]),
                    (c, [t - 1, 0, 0]),
                ];
                assert_eq!(f.orient3d(p), 0);
            }
        }
    }
}

/// Integer points on the sphere of radius 5 around (8, 8, 8), in a box of period 16.
fn sphere_points() -> Vec<Vec3> {
    let mut v = Vec::new();
    for x in -5i32..=5 {
        for y in -5i32..=5 {
            for z in -5i32..=5 {
                if x * x + y * y + z * z == 25 {
                    v.push([8.0 + x as f64, 8.0 + y as f64, 8.0 + z as f64]);
                }
            }
        }
    }
    v
}

fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![vec![]];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for i in 0..n {
            let mut q = p.clone();
            q.insert(i, n - 1);
            out.push(q);
        }
    }
    out
}

fn parity(p: &[usize]) -> i32 {
    let mut s = 1;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            if p[i] > p[j] {
                s = -s;
            }
        }
    }
    s
}

/// The perturbed insphere is an alternating function of its five arguments (it is a 5x5 determinant
/// of perturbed rows), never zero when the first four are a tetrahedron, and equal to the sign of an
/// explicit, exactly evaluated, tiny lift perturbation.
#[test]
fn symbolic_perturbation_is_consistent_and_matches_explicit_lift() {
    let sp = sphere_points();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let perms = permutations(5);
    assert_eq!(perms.len(), 120);
    // Nodes are the sphere points in a shuffled order; images of them as well.
    let f = Frame {
        base: sp.clone().into(),
        len: [16.0, 16.0, 16.0],
        shear: [0.0, 0.0],
    };
    let mut tested = 0;
    for _ in 0..300 {
        let mut idx: Vec<u32> = (0..sp.len() as u32).collect();
        for i in 0..5 {
            let j = rng.random_range(i..idx.len());
            idx.swap(i, j);
        }
        let t: [i8; 3] = [0, 1, 2].map(|_| rng.random_range(-2..=2));
        let p: [Image; 5] = [0, 1, 2, 3, 4].map(|i| (idx[i], t));
        assert_eq!(f.insphere(p), 0, "cospherical");
        let reference = f.insphere_sos(p);
        for perm in &perms {
            let q: [Image; 5] = [0, 1, 2, 3, 4].map(|i| p[perm[i]]);
            let s = f.insphere_sos(q);
            let tet = f.orient3d([q[0], q[1], q[2], q[3]]);
            if tet != 0 {
                assert_ne!(s, 0, "{q:?}");
            }
            assert_eq!(s, parity(perm) * reference, "{q:?}");
            // Explicit lift perturbation eps_i = 2^-(60 + 140 rank), rank 0 = largest key.
            let mut order: Vec<usize> = (0..5).collect();
            order.sort_by(|&a, &b| (q[b].0, q[b].1).cmp(&(q[a].0, q[a].1)));
            let mut eps = [0.0f64; 5];
            for (rank, &i) in order.iter().enumerate() {
                eps[i] = 2f64.powi(-(60 + 140 * rank as i32));
            }
            let lift = [0, 1, 2, 3].map(|i| {
                super::expansion::grow(&super::expansion::from_pair(eps[i], 0.0), -eps[4])
            });
            assert_eq!(f.insphere_exact(q, Some(&lift)), s, "{q:?}");
            tested += 1;
        }
    }
    assert!(tested >= 30000);
}

// ---------------------------------------------------------------------------------------------
// Triangulations.

/// Builds and validates, and checks the structural invariants independently of `validate`.
fn build_checked(pts: &[Vec3], b: PeriodicBox) -> PeriodicDelaunay {
    let t = PeriodicDelaunay::build(pts, b).unwrap_or_else(|e| panic!("{e}"));
    t.validate(pts).unwrap_or_else(|e| panic!("{e}"));
    let (v, e, tt) = (
        t.num_nodes() as i64,
        t.edges().len() as i64,
        t.tetrahedra().len() as i64,
    );
    // Every face in exactly two tetrahedra, so F = 2T; 3-torus: V - E + F - T = 0.
    let mut faces = std::collections::HashMap::new();
    for fc in t.faces() {
        let (key, _) = super::build::normalise(fc.vertices);
        let mut key = key;
        key.sort_unstable();
        *faces.entry(key).or_insert(0) += 1;
    }
    assert!(faces.values().all(|&c| c == 2));
    let f = faces.len() as i64;
    assert_eq!(f, 2 * tt);
    assert_eq!(v - e + f - tt, 0, "Euler characteristic");
    // Faces are oriented towards their opposite vertex; adjacency is symmetric; volumes positive.
    let fr = t.frame(pts.to_vec());
    for v in t.tetrahedra() {
        use crate::geometry::{cross, dot, sub};
        let c = v.map(|q| fr.coord(q));
        let (u, w, x) = (sub(c[1], c[0]), sub(c[2], c[0]), sub(c[3], c[0]));
        assert!(dot(u, cross(w, x)) > 0.0, "det[b-a, c-a, d-a] > 0");
    }
    for fc in t.faces() {
        let [a, bb, c] = fc.vertices;
        assert_eq!(fr.orient3d([a, bb, c, fc.opposite]), -1);
        let (u, s) = t.adjacent(fc.tet, fc.face);
        let back = (0..4)
            .find(|&k| t.adjacent(u, k).0 == fc.tet && t.adjacent(u, k).1 == [-s[0], -s[1], -s[2]]);
        assert!(back.is_some());
    }
    // Every node is in some tetrahedron and the neighbour lists are symmetric.
    for i in 0..pts.len() {
        assert!(!t.neighbours(i).is_empty());
        for &(j, s) in t.neighbours(i) {
            assert!(t
                .neighbours(j as usize)
                .contains(&(i as u32, [-s[0], -s[1], -s[2]])));
        }
    }
    t
}

#[test]
fn random_points_general_position() {
    for (n, seed) in [(300, 2), (2000, 3)] {
        let (pts, b) = random_points(n, seed);
        let t = build_checked(&pts, b);
        let gap = t.gap_edges().count();
        assert!(gap > 0, "the 3-torus closure has edges across the gap");
        for e in t.gap_edges() {
            let d = {
                let (pi, pj) = (pts[e.i as usize], pts[e.j as usize]);
                let s = e.shift;
                let dz = pj[2] + s[2] as f64 * t.lz() - pi[2];
                dz.abs()
            };
            assert!(d >= t.gap() - 1e-12, "gap edges are longer than the gap");
        }
        eprintln!(
            "n {n}: {} tets, {} edges, {gap} across the gap, margin {:?}",
            t.tetrahedra().len(),
            t.edges().len(),
            t.margin()
        );
    }
}

fn lattice_neighbours_in_plane(nx: usize, ny: usize, nz: usize, ng: usize) {
    let (pts, b, ijk) = lattice(nx, ny, nz, ng);
    let t = build_checked(&pts, b);
    let layers = nz + 2 * ng;
    // Every node of an interior layer has its 6 in-plane neighbours at distance 1 (exactly 6).
    for i in 0..pts.len() {
        let k = ijk[i][2];
        if k == 0 || k + 1 == layers {
            continue;
        }
        let mut inplane = 0;
        for &(j, s) in t.neighbours(i) {
            if ijk[j as usize][2] != k {
                continue;
            }
            assert_eq!(s[2], 0);
            let pj = b.image(pts[j as usize], [s[0], s[1]].map(i32::from));
            let d = crate::geometry::norm(crate::geometry::sub(pj, pts[i]));
            assert!(
                (d - 1.0).abs() < 1e-12,
                "in-plane neighbour at distance {d}"
            );
            inplane += 1;
        }
        assert_eq!(inplane, 6, "node {i} {:?}", ijk[i]);
    }
    // Periodic consistency: the xy displacement set over edges crossing the left boundary equals
    // that over edges crossing the right one, and the same for y.
    let disp = |e: &Edge| {
        let sh = t.shear();
        let pj = [
            pts[e.j as usize][0] + e.shift[0] as f64 * b.lx + e.shift[2] as f64 * sh[0],
            pts[e.j as usize][1] + e.shift[1] as f64 * b.ly + e.shift[2] as f64 * sh[1],
        ];
        [pj[0] - pts[e.i as usize][0], pj[1] - pts[e.i as usize][1]]
    };
    for axis in 0..2 {
        let plus = t.edges().iter().filter(|e| e.shift[axis] == 1).count();
        let minus = t.edges().iter().filter(|e| e.shift[axis] == -1).count();
        assert!(plus + minus > 0);
        // Each crossing edge, seen from either end, crosses once: counts of crossings per node
        // along +axis and -axis sum the same over all nodes.
        let mut from = 0;
        let mut to = 0;
        for i in 0..pts.len() {
            for &(_, s) in t.neighbours(i) {
                from += (s[axis] > 0) as usize;
                to += (s[axis] < 0) as usize;
            }
        }
        assert_eq!(from, to);
        for e in t.edges() {
            let d = disp(e);
            assert!(
                d[0].abs() < b.lx / 2.0 && d[1].abs() < b.ly / 2.0,
                "edge shorter than half the box"
            );
        }
    }
    eprintln!(
        "lattice {:?}: {} tets {} edges margin {:?}",
        [nx, ny, nz, ng],
        t.tetrahedra().len(),
        t.edges().len(),
        t.margin()
    );
}

#[test]
fn lattice_8_10_2_1() {
    lattice_neighbours_in_plane(8, 10, 2, 1);
}

#[test]
fn lattice_12_14_3_1() {
    lattice_neighbours_in_plane(12, 14, 3, 1);
}

#[test]
fn perturbed_lattice_clusters_and_near_coplanar() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let pert: Vec<Vec3> = pts
        .iter()
        .map(|p| {
            b.wrap([0, 1, 2].map(|k| p[k] + rng.random_range(-0.25..0.25)))
                .0
        })
        .collect();
    build_checked(&pert, b);
    // Clusters: 10 tight clusters of 60 points.
    let b = PeriodicBox::new(10.0, 10.0);
    let mut pts = Vec::new();
    for _ in 0..10 {
        let c = [
            rng.random_range(0.0..10.0),
            rng.random_range(0.0..10.0),
            rng.random_range(0.0..2.0),
        ];
        for _ in 0..60 {
            let p = [0, 1, 2].map(|k| c[k] + 0.05 * (rng.random::<f64>() - 0.5));
            pts.push(b.wrap(p).0);
        }
    }
    build_checked(&pts, b);
    // Near-coplanar: z in [0, 1e-7).
    let pts: Vec<Vec3> = (0..400)
        .map(|_| {
            [
                rng.random_range(0.0..10.0),
                rng.random_range(0.0..10.0),
                rng.random_range(0.0..1e-7),
            ]
        })
        .collect();
    build_checked(&pts, b);
    // Tiny boxes without exact ties are fine: 20 points in a 4.3 box, the lattice with lx = 1.
    let (pts, b) = random_points(20, 1);
    build_checked(&pts, b);
    let (pts, b, _) = lattice(1, 2, 2, 0);
    build_checked(&pts, b);
}

fn shifted_edges(edges: &[Edge], w: &[[i32; 2]], relabel: &[u32]) -> Vec<Edge> {
    let mut out: Vec<Edge> = edges
        .iter()
        .map(|e| {
            // p_i' = p_i + t - w_i L  =>  s' = s + w_j - w_i
            let (i, j) = (e.i as usize, e.j as usize);
            let o = e.shift.map(i32::from);
            let s = [o[0] + w[j][0] - w[i][0], o[1] + w[j][1] - w[i][1], o[2]];
            let s = crate::delaunay::predicates::narrow_offset(s).expect("small shift");
            Edge::between((relabel[i], [0, 0, 0]), (relabel[j], s))
        })
        .collect();
    out.sort_unstable();
    out
}

#[test]
fn random_translation_gives_same_edges() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (pts, b) = random_points(1000, 4);
    let t0 = PeriodicDelaunay::build(&pts, b).unwrap();
    for _ in 0..3 {
        let tr = [
            rng.random_range(-30.0..30.0),
            rng.random_range(-30.0..30.0),
            rng.random_range(-5.0..5.0),
        ];
        let (moved, w): (Vec<Vec3>, Vec<[i32; 2]>) = pts
            .iter()
            .map(|p| b.wrap([p[0] + tr[0], p[1] + tr[1], p[2] + tr[2]]))
            .unzip();
        let t1 = PeriodicDelaunay::build(&moved, b).unwrap();
        t1.validate(&moved).unwrap();
        let id: Vec<u32> = (0..pts.len() as u32).collect();
        // t1's edges expressed in the original frame: s = s' - w_j + w_i.
        let neg: Vec<[i32; 2]> = w.iter().map(|s| [-s[0], -s[1]]).collect();
        assert_eq!(shifted_edges(t1.edges(), &neg, &id), t0.edges());
    }
}

/// Translating the lattice by one lattice vector maps it onto itself with the nodes relabelled.
/// Returns how many edges differ (the tie-break is keyed on node indices, which the relabelling
/// permutes, so on exactly cospherical sets the choices may differ; in-plane edges never do).
fn lattice_translation(dx: f64, dy: f64) -> (usize, usize) {
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let t0 = PeriodicDelaunay::build(&pts, b).unwrap();
    let (moved, w): (Vec<Vec3>, Vec<[i32; 2]>) = pts
        .iter()
        .map(|p| b.wrap([p[0] + dx, p[1] + dy, p[2]]))
        .unzip();
    let t1 = PeriodicDelaunay::build(&moved, b).unwrap();
    t1.validate(&moved).unwrap();
    // relabel[i] = the node of the original lattice at node i's new position.
    let mut pos: std::collections::HashMap<[u64; 3], u32> = std::collections::HashMap::new();
    for (i, p) in pts.iter().enumerate() {
        pos.insert(p.map(|x| x.to_bits()), i as u32);
    }
    let relabel: Vec<u32> = moved
        .iter()
        .map(|p| {
            *pos.get(&p.map(|x| x.to_bits()))
                .expect("exact lattice image")
        })
        .collect();
    let neg: Vec<[i32; 2]> = w.iter().map(|s| [-s[0], -s[1]]).collect();
    // Positions: moved[i] = pts[relabel[i]] exactly, and moved[i] = pts[i] + t - w_i L.
    let mine = shifted_edges(t1.edges(), &vec![[0, 0]; pts.len()], &relabel);
    let _ = neg;
    let a: std::collections::HashSet<Edge> = mine.iter().copied().collect();
    let c: std::collections::HashSet<Edge> = t0.edges().iter().copied().collect();
    (a.symmetric_difference(&c).count(), a.len())
}

#[test]
fn lattice_translation_gives_same_edges() {
    let (diff, n) = lattice_translation(1.0, 0.0);
    eprintln!("lattice +1 x: {diff} of {n} edges differ");
    assert_eq!(diff, 0);
}

// ---------------------------------------------------------------------------------------------
// Errors.

#[test]
fn every_error_path_returns_its_variant() {
    let b = PeriodicBox::new(4.0, 4.0);
    let ok: Vec<Vec3> = vec![
        [0.1, 0.2, 0.3],
        [1.3, 0.4, 0.1],
        [0.7, 2.9, 0.8],
        [3.1, 1.7, 0.2],
        [2.2, 2.6, 1.1],
        [1.9, 1.1, 0.55],
    ];
    let e = PeriodicDelaunay::build(&ok, PeriodicBox::new(0.0, 4.0)).unwrap_err();
    assert!(
        matches!(e, DelaunayError::InvalidBox { .. }) && e.to_string().contains("lx = 0"),
        "{e}"
    );
    let e = PeriodicDelaunay::build(&ok, PeriodicBox::new(4.0, f64::NAN)).unwrap_err();
    assert!(
        matches!(e, DelaunayError::InvalidBox { .. }) && e.to_string().contains("NaN"),
        "{e}"
    );
    for gap in [0.0, -1.0, f64::INFINITY] {
        let e = PeriodicDelaunay::build_with(&ok, b, &Options { gap, lz: None }).unwrap_err();
        assert_eq!(e, DelaunayError::InvalidGap { gap });
        assert!(e.to_string().contains(&gap.to_string()), "{e}");
    }
    let e = PeriodicDelaunay::build(&ok[..3], b).unwrap_err();
    assert_eq!(e, DelaunayError::TooFewPoints { n: 3 });
    assert!(e.to_string().contains('3'));
    let mut bad = ok.clone();
    bad[2][1] = f64::NAN;
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert!(
        matches!(e, DelaunayError::NonFinite { index: 2, .. }) && e.to_string().contains("point 2"),
        "{e}"
    );
    bad[2][1] = f64::NEG_INFINITY;
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert!(
        matches!(e, DelaunayError::NonFinite { index: 2, .. }) && e.to_string().contains("inf"),
        "{e}"
    );
    let mut bad = ok.clone();
    bad[2][1] = 5e-324; // subnormal: the expansions could underflow
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert!(
        matches!(e, DelaunayError::OutOfRange { index: 2, .. })
            && e.to_string().contains("point 2"),
        "{e}"
    );
    let mut bad = ok.clone();
    bad[4][2] = -1e60;
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert!(
        matches!(e, DelaunayError::OutOfRange { index: 4, .. })
            && e.to_string().contains("point 4"),
        "{e}"
    );
    let e = PeriodicDelaunay::build(&ok, PeriodicBox::new(4.0, 1e51)).unwrap_err();
    assert!(matches!(e, DelaunayError::InvalidBox { .. }), "{e}");
    let mut bad = ok.clone();
    bad[3] = [4.0, 1.0, 0.0];
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert!(
        matches!(e, DelaunayError::OutsideBox { index: 3, .. })
            && e.to_string().contains("point 3"),
        "{e}"
    );
    bad[3] = [1.0, -1e-300, 0.0];
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert!(
        matches!(e, DelaunayError::OutsideBox { index: 3, .. }),
        "{e}"
    );
    let mut bad = ok.clone();
    bad.push(ok[1]);
    let e = PeriodicDelaunay::build(&bad, b).unwrap_err();
    assert_eq!(
        e,
        DelaunayError::Coincident {
            first: 1,
            second: 6,
            point: ok[1]
        }
    );
    assert!(e.to_string().contains("points 1 and 6"), "{e}");
    // On the plane z = x/2 + y/4 (dyadic, so exactly).
    let flat: Vec<Vec3> = (0..10)
        .map(|i| {
            let (x, y) = (0.25 * i as f64, 0.125 * (i * i % 7) as f64);
            [x, y, 0.5 * x + 0.25 * y]
        })
        .collect();
    let Err(e) = PeriodicDelaunay::build(&flat, b) else {
        panic!("coplanar input is rejected")
    };
    assert_eq!(e, DelaunayError::Coplanar { n: 10 });
    assert!(e.to_string().contains("10 points"), "{e}");
    let line: Vec<Vec3> = (0..6)
        .map(|i| [0.5 * i as f64, 0.25 * i as f64, 0.0])
        .collect();
    assert_eq!(
        PeriodicDelaunay::build(&line, b).err(),
        Some(DelaunayError::Coplanar { n: 6 })
    );
    // Too small for the tie-break: in a 1 x 1 box the images of node 0 make a unit square, co-circular,
    // and the empty sphere through it and node 1 holds four images of node 0.
    let pts = vec![
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.5],
        [0.5, 0.5, 1.5],
        [0.0, 0.5, 1.0],
    ];
    let bb = PeriodicBox::new(1.0, 1.0);
    let Err(e) = PeriodicDelaunay::build(&pts, bb) else {
        panic!("exact ties between images of one node are rejected")
    };
    assert!(matches!(e, DelaunayError::BoxTooSmall { .. }), "{e}");
    assert!(e.to_string().contains("box too small"), "{e}");
    // A box so narrow against the points' spread in z that the image cloud would need images more
    // periods away than an image can name (`MAX_OFFSET`): an error naming the box, not a panic.
    let tall: Vec<Vec3> = (0..6)
        .map(|i| {
            [
                0.013 * (i % 3) as f64,
                0.017 * (i % 2) as f64,
                4.0 * i as f64,
            ]
        })
        .collect();
    let narrow = PeriodicBox::new(0.05, 0.05);
    let e = PeriodicDelaunay::build(&tall, narrow).expect_err("too narrow a box");
    assert!(e.to_string().contains("periods away"), "{e}");
    // Validation reports a mismatch instead of panicking.
    let t = PeriodicDelaunay::build(&ok, b).unwrap();
    assert!(t.validate(&ok[..4]).is_err());
}

/// A validation that cannot fail proves nothing: a corrupted triangulation is caught.
#[test]
fn validate_catches_corruption() {
    let (pts, b) = random_points(200, 6);
    let t = PeriodicDelaunay::build(&pts, b).unwrap();
    t.validate(&pts).unwrap();
    // Moving one point far changes the Delaunay property.
    let mut moved = pts.clone();
    moved[0] = [pts[0][0], pts[0][1], pts[0][2] + 0.9];
    assert!(t.validate(&moved).is_err());
    // Dropping a tetrahedron opens faces; flipping one inverts it.
    let mut bad = t.clone();
    bad.tets.pop();
    assert!(bad.validate(&pts).unwrap_err().contains("not shared"));
    let mut bad = t.clone();
    let mut v = bad.tets.row(5);
    v.swap(0, 1);
    bad.tets.set_row(5, v);
    assert!(bad.validate(&pts).unwrap_err().contains("orient"));
    let mut bad = t.clone();
    bad.edges.pop();
    assert!(bad.validate(&pts).is_err());
}

// ---------------------------------------------------------------------------------------------
// Update.

fn fresh_edges(pts: &[Vec3], b: PeriodicBox, gap: f64) -> (Vec<Edge>, f64) {
    let t = PeriodicDelaunay::build_with(pts, b, &Options { gap, lz: None }).unwrap();
    (t.edges().to_vec(), t.lz())
}

#[test]
fn update_keeps_or_rebuilds_and_always_matches_a_fresh_build() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut pts, b) = random_points(400, 8);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let (mut kept, mut repaired, mut rebuilt) = (0, 0, 0);
    for step in 0..30 {
        let amp = [1e-9, 0.001, 0.01, 0.03, 0.3][step % 5];
        let new: Vec<Vec3> = pts
            .iter()
            .map(|p| {
                b.wrap([0, 1, 2].map(|k| p[k] + rng.random_range(-amp..amp)))
                    .0
            })
            .collect();
        let lz_before = t.lz();
        match t.update(&new).unwrap() {
            UpdateOutcome::Kept => {
                kept += 1;
                assert_eq!(t.lz(), lz_before);
            }
            UpdateOutcome::Repaired { flips } => {
                eprintln!("step {step}: amplitude {amp}: {flips} flips");
                assert_eq!(t.lz(), lz_before);
                repaired += 1;
            }
            UpdateOutcome::Rebuilt(r) => {
                eprintln!("step {step}: amplitude {amp}: rebuilt ({r:?})");
                rebuilt += 1
            }
        }
        t.validate(&new)
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        // A kept triangulation has the old z period: compare with a fresh build of that period.
        let gap = t.lz()
            - (new.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
                - new.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min));
        let (fresh, lz) = fresh_edges(&new, b, gap);
        assert!((lz - t.lz()).abs() < 1e-9);
        if lz == t.lz() {
            assert_eq!(fresh, t.edges(), "step {step}");
        }
        pts = new;
    }
    eprintln!("update: {kept} kept, {repaired} repaired, {rebuilt} rebuilt");
    assert!(kept > 0 && repaired > 0 && rebuilt > 0);
}

#[test]
fn update_follows_wraps_exactly() {
    // A uniform translation keeps the Delaunay triangulation; nodes that wrap change offsets only.
    let (pts, b) = random_points(500, 9);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let moved: Vec<Vec3> = pts
        .iter()
        .map(|p| b.wrap([p[0] + 0.37, p[1] - 0.81, p[2]]).0)
        .collect();
    assert_eq!(t.update(&moved).unwrap(), UpdateOutcome::Kept);
    t.validate(&moved).unwrap();
    let fresh = PeriodicDelaunay::build(&moved, b).unwrap();
    assert_eq!(fresh.edges(), t.edges());
    // The lattice moved by exactly one lattice vector: kept, and equal to a fresh build.
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let moved: Vec<Vec3> = pts
        .iter()
        .map(|p| b.wrap([p[0] + 1.0, p[1], p[2]]).0)
        .collect();
    assert_eq!(t.update(&moved).unwrap(), UpdateOutcome::Kept);
    t.validate(&moved).unwrap();
    assert_eq!(
        PeriodicDelaunay::build(&moved, b).unwrap().edges(),
        t.edges()
    );
}

#[test]
fn update_rebuilds_when_the_gap_closes_and_rejects_bad_input() {
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let mut moved = pts.clone();
    let top = (0..pts.len())
        .max_by(|&i, &j| pts[i][2].total_cmp(&pts[j][2]))
        .unwrap();
    moved[top][2] += 2.0;
    assert_eq!(
        t.update(&moved).unwrap(),
        UpdateOutcome::Rebuilt(RebuildReason::GapClosing)
    );
    t.validate(&moved).unwrap();
    assert!((t.lz() - (3.0 * DZ + 2.0 + 3.0)).abs() < 1e-12);
    // Errors leave the triangulation as it was.
    let before = t.edges().to_vec();
    let e = t.update(&moved[..10]).unwrap_err();
    assert_eq!(
        e,
        DelaunayError::WrongCount {
            expected: moved.len(),
            got: 10
        }
    );
    assert!(e.to_string().contains("10 points"));
    let mut bad = moved.clone();
    bad[7][0] = f64::NAN;
    assert!(matches!(
        t.update(&bad),
        Err(DelaunayError::NonFinite { index: 7, .. })
    ));
    bad[7][0] = -0.5;
    assert!(matches!(
        t.update(&bad),
        Err(DelaunayError::OutsideBox { index: 7, .. })
    ));
    let mut dup = moved.clone();
    dup[3] = dup[4];
    assert!(matches!(
        t.update(&dup),
        Err(DelaunayError::Coincident {
            first: 3,
            second: 4,
            ..
        })
    ));
    assert_eq!(t.edges(), &before[..]);
    t.validate(&moved).unwrap();
}

#[test]
fn update_from_the_degenerate_lattice() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let mut outcomes = Vec::new();
    for amp in [1e-6, 1e-3, 0.02, 0.25] {
        let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
        let new: Vec<Vec3> = pts
            .iter()
            .map(|p| {
                b.wrap([0, 1, 2].map(|k| p[k] + rng.random_range(-amp..amp)))
                    .0
            })
            .collect();
        let lz = t.lz();
        let out = t.update(&new).unwrap();
        t.validate(&new)
            .unwrap_or_else(|e| panic!("amplitude {amp}: {e}"));
        let zr = new.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
            - new.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
        let gap = if matches!(out, UpdateOutcome::Rebuilt(_)) {
            3.0
        } else {
            lz - zr
        };
        let fresh = PeriodicDelaunay::build_with(&new, b, &Options { gap, lz: None }).unwrap();
        assert_eq!(fresh.edges(), t.edges(), "amplitude {amp}: {out:?}");
        outcomes.push((amp, out));
    }
    eprintln!("lattice updates: {outcomes:?}");
}

#[test]
fn insert_and_remove_rebuild_with_swap_remove_indices() {
    let (pts, b) = random_points(200, 12);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let i = t.insert([1.234, 2.345, 0.5]).unwrap();
    assert_eq!(i, 200);
    let mut p2 = pts.clone();
    p2.push([1.234, 2.345, 0.5]);
    t.validate(&p2).unwrap();
    assert_eq!(t.positions(), &p2[..]);
    // Inserting on top of a node is refused and changes nothing.
    let e = t.insert(pts[5]).unwrap_err();
    assert!(
        matches!(
            e,
            DelaunayError::Coincident {
                first: 5,
                second: 201,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(t.num_nodes(), 201);
    t.remove(7).unwrap();
    p2.swap_remove(7);
    t.validate(&p2).unwrap();
    assert_eq!(PeriodicDelaunay::build(&p2, b).unwrap().edges(), t.edges());
    let e = t.remove(500).unwrap_err();
    assert_eq!(e, DelaunayError::NoSuchNode { node: 500, n: 200 });
    assert!(e.to_string().contains("no node 500"));
}

/// Many seeds and distributions, including near-degenerate ones (the lattice jittered by 1e-12, by
/// single ulps, grid points). Slow in a debug build: `cargo test --release -- --ignored stress`.
#[test]
#[ignore]
fn stress_many_configurations() {
    let mut count = 0;
    for seed in 0..40u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let (lat, lb, _) = lattice(8, 10, 2, 1);
        let amp = [1e-12, 1e-9, 1e-6, 0.1][seed as usize % 4];
        let jit: Vec<Vec3> = lat
            .iter()
            .map(|p| {
                lb.wrap([0, 1, 2].map(|k| p[k] + rng.random_range(-amp..amp)))
                    .0
            })
            .collect();
        let ulp: Vec<Vec3> = lat
            .iter()
            .map(|p| {
                let q = p.map(|x| {
                    // One ulp up; zeros stay (their next double is subnormal, which is refused).
                    if x != 0.0 && rng.random::<bool>() {
                        f64::from_bits(x.to_bits() + 1)
                    } else {
                        x
                    }
                });
                lb.wrap(q).0
            })
            .collect();
        // Integer grid points in a box of 6 x 6, z in 0..3: massively cospherical.
        let gb = PeriodicBox::new(6.0, 6.0);
        let mut grid: Vec<Vec3> = Vec::new();
        for x in 0..6 {
            for y in 0..6 {
                for z in 0..3 {
                    if rng.random_range(0..4) != 0 {
                        grid.push([x as f64, y as f64, z as f64]);
                    }
                }
            }
        }
        let (rp, rb) = random_points(500 + 50 * seed as usize, seed);
        let cases = [
            ("jitter", jit, lb),
            ("ulp", ulp, lb),
            ("grid", grid, gb),
            ("random", rp, rb),
        ];
        for (name, pts, b) in cases {
            match PeriodicDelaunay::build(&pts, b) {
                Ok(t) => {
                    t.validate(&pts)
                        .unwrap_or_else(|e| panic!("seed {seed} {name}: {e}"));
                    count += 1;
                }
                Err(DelaunayError::BoxTooSmall { .. }) => {}
                Err(e) => panic!("seed {seed} {name}: {e}"),
            }
        }
    }
    eprintln!("{count} configurations validated");
    assert!(count > 100);
}

/// Updates from near-degenerate starts: every outcome validates and equals a fresh build.
/// `cargo test --release -- --ignored stress`.
#[test]
#[ignore]
fn stress_updates() {
    let mut outcomes = std::collections::HashMap::new();
    for seed in 0..12u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(2000 + seed);
        let (mut pts, b) = if seed % 2 == 0 {
            let (p, b, _) = lattice(8, 10, 2, 1);
            (p, b)
        } else {
            random_points(600, seed)
        };
        let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
        for step in 0..8 {
            let amp = [1e-9, 1e-4, 1e-3, 1e-2][step % 4];
            let new: Vec<Vec3> = pts
                .iter()
                .map(|p| {
                    b.wrap([0, 1, 2].map(|k| p[k] + rng.random_range(-amp..amp)))
                        .0
                })
                .collect();
            let out = t.update(&new).unwrap();
            t.validate(&new)
                .unwrap_or_else(|e| panic!("seed {seed} step {step}: {e}"));
            let zr = new.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max)
                - new.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
            let fresh = PeriodicDelaunay::build_with(
                &new,
                b,
                &Options {
                    gap: t.lz() - zr,
                    lz: None,
                },
            )
            .unwrap();
            if fresh.lz() == t.lz() {
                assert_eq!(fresh.edges(), t.edges(), "seed {seed} step {step}: {out:?}");
            }
            let key = match out {
                UpdateOutcome::Kept => "kept".to_string(),
                UpdateOutcome::Repaired { .. } => "repaired".to_string(),
                UpdateOutcome::Rebuilt(r) => format!("rebuilt {r:?}"),
            };
            *outcomes.entry(key).or_insert(0) += 1;
            pts = new;
        }
    }
    eprintln!("{outcomes:?}");
}

#[test]
fn faces_as_engine_triangles() {
    let (pts, b, ijk) = lattice(8, 10, 2, 1);
    let t = PeriodicDelaunay::build(&pts, b).unwrap();
    // Triangles of the top epithelial-like layer (k = 2) whose fourth vertex is in layer 1: each once.
    let mut tris = std::collections::HashSet::new();
    let mut crossing = 0;
    for fc in t.faces() {
        let Some(tr) = fc.triangle() else {
            crossing += 1;
            continue;
        };
        assert_eq!(tr.shift[0], [0, 0]);
        let layer = |n: u32| ijk[n as usize][2];
        if tr.v.iter().all(|&n| layer(n) == 2) && layer(fc.opposite.0) == 1 {
            let mut rest = [(tr.v[1], tr.shift[1]), (tr.v[2], tr.shift[2])];
            rest.sort_unstable();
            tris.insert((tr.v[0], rest));
            // Same geometry as the face: the triangle's vertices are the face's, translated.
            let p = |n: u32, s: [i32; 2]| b.image(pts[n as usize], s);
            let d = crate::geometry::sub(p(tr.v[1], tr.shift[1]), p(tr.v[0], tr.shift[0]));
            assert!(
                (crate::geometry::norm(d) - 1.0).abs() < 1e-12,
                "in-plane triangle edges have length 1"
            );
        }
    }
    assert!(crossing > 0);
    // A flat triangulated layer of 80 nodes on a torus has 160 triangles; each is seen from below once.
    assert_eq!(tris.len(), 160);
}

#[test]
fn thin_and_anisotropic_boxes() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for (lx, ly, zr, n) in [
        (50.0, 2.0, 2.0, 200),
        (3.0, 3.0, 20.0, 150),
        (40.0, 40.0, 0.5, 800),
    ] {
        let b = PeriodicBox::new(lx, ly);
        let pts: Vec<Vec3> = (0..n)
            .map(|_| {
                [
                    rng.random_range(0.0..lx),
                    rng.random_range(0.0..ly),
                    rng.random_range(0.0..zr),
                ]
            })
            .collect();
        let t = build_checked(&pts, b);
        eprintln!(
            "box {lx} x {ly}, z {zr}: {} tets, margin {:?}",
            t.tetrahedra().len(),
            t.margin()
        );
    }
}
/// Where the lattice is exactly degenerate in the final triangulation: nowhere. Within the slab no
/// tetrahedron of either lattice has a fifth point on its sphere; with 5 layers ([12,14,3,1]) the top and
/// bottom layers are exact translates of each other in x and y, and an unsheared z closure made the
/// tetrahedra across the gap carry exact ties (and coplanarities no flip resolves). The sheared closure
/// (`SHEAR`) leaves none.
#[test]
fn lattice_has_no_ties_with_the_sheared_closure() {
    for (nx, ny, nz, ng) in [(8, 10, 2, 1), (12, 14, 3, 1)] {
        let (pts, b, ijk) = lattice(nx, ny, nz, ng);
        let t = PeriodicDelaunay::build(&pts, b).unwrap();
        let f = t.frame(pts.clone());
        let g = super::grid::Grid::new(&pts);
        let (mut ties, mut gap_ties) = (0, 0);
        for v in t.tetrahedra() {
            let rv = [v[1], v[0], v[2], v[3]];
            let (c, r, err) = super::build::circumsphere(&f, rv);
            let gap = v.iter().any(|x| x.1[2] != v[0].1[2]);
            let _ = g.for_each_near(
                &f,
                c,
                r + 2.0 * err + 1e-9,
                |im| {
                    if !v.contains(&im) && f.insphere([rv[0], rv[1], rv[2], rv[3], im]) == 0 {
                        ties += 1;
                        if gap {
                            gap_ties += 1;
                        }
                    }
                    Ok::<(), ()>(())
                },
                |_| (),
            );
        }
        let _ = ijk;
        eprintln!(
            "{:?}: {ties} tied (tet, point) pairs, {gap_ties} in gap-crossing tets",
            [nx, ny, nz, ng]
        );
        assert_eq!((ties, gap_ties), (0, 0));
        t.validate(&pts).unwrap();
    }
}

// ---------------------------------------------------------------------------------------------
// Skin certificates.

/// `pts`, each coordinate moved by a uniform amount in `(-amp, amp)`, wrapped into `b`.
fn jitter(pts: &[Vec3], b: PeriodicBox, amp: f64, rng: &mut ChaCha8Rng) -> Vec<Vec3> {
    pts.iter()
        .map(|p| {
            b.wrap([
                p[0] + rng.random_range(-amp..amp),
                p[1] + rng.random_range(-amp..amp),
                p[2] + rng.random_range(-amp..amp),
            ])
            .0
        })
        .collect()
}

/// The certified predicates of a triangulation: for every tetrahedron `t` and `k` in 0..5 with a
/// nonzero tolerance, `(t, k, points)` (`k = 4`: the orientation's four points; else face `k`'s five,
/// the far vertex last), in the order the certificate evaluates them.
fn certified_predicates(t: &PeriodicDelaunay, c: &Certificate) -> Vec<(usize, usize, Vec<Image>)> {
    let mut out = Vec::new();
    for (ti, v) in t.tetrahedra().rows().enumerate() {
        let rv = [v[1], v[0], v[2], v[3]];
        for k in 0..5 {
            if c.tol[ti][k] == Tol::ZERO {
                continue;
            }
            let pts: Vec<Image> = if k == 4 {
                rv.to_vec()
            } else {
                vec![rv[0], rv[1], rv[2], rv[3], t.opposite(ti, k).unwrap()]
            };
            out.push((ti, k, pts));
        }
    }
    out
}

/// The exact sign of a predicate of [`certified_predicates`]: `orient3d` of four points, `insphere` of
/// five.
fn exact_sign(f: &Frame, q: &[Image]) -> i32 {
    if q.len() == 4 {
        f.orient3d([q[0], q[1], q[2], q[3]])
    } else {
        f.insphere([q[0], q[1], q[2], q[3], q[4]])
    }
}

/// Every tolerance of a certificate is honoured: moving the points of a certified predicate to random
/// corners of their tolerance box (each coordinate +-tol, the extreme placements) never changes its exact
/// sign. On random points and on a perturbed lattice (near-degenerate), where most tolerances are a
/// sizeable fraction of the top skin, so the test has something to fail on.
#[test]
fn certificate_tolerances_are_honoured_at_the_corners_of_their_boxes() {
    let (lat, lb, _) = lattice(6, 6, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let jittered = jitter(&lat, lb, 0.05, &mut rng);
    let (rp, rb) = random_points(400, 5);
    for (pts, b) in [(rp, rb), (jittered, lb)] {
        let t = PeriodicDelaunay::build(&pts, b).unwrap();
        let c = t.certificate(pts.clone());
        let tols: Vec<f64> = c.tol.iter().flatten().map(|&x| f64::from(x)).collect();
        let sizeable = tols.iter().filter(|&&x| x > 0.25 * c.top).count();
        assert!(
            sizeable * 2 > tols.len(),
            "only {sizeable} of {} tolerances above a quarter of the top skin",
            tols.len()
        );
        let mut f = t.frame(pts.clone());
        let mut checked = 0;
        for (ti, k, q) in certified_predicates(&t, &c) {
            let tol = f64::from(c.tol[ti][k]);
            let nodes: Vec<u32> = q.iter().map(|x| x.0).collect();
            for _ in 0..4 {
                for &nd in &nodes {
                    let p = pts[nd as usize];
                    f.base.to_mut()[nd as usize] = [0, 1, 2].map(|d| {
                        p[d] + if rng.random_bool(0.5) { tol } else { -tol } * (1.0 - 1e-9)
                    });
                }
                let want = if k == 4 { 1 } else { -1 };
                assert_eq!(
                    exact_sign(&f, &q),
                    want,
                    "tetrahedron {ti} predicate {k} tolerance {tol}"
                );
                for &nd in &nodes {
                    f.base.to_mut()[nd as usize] = pts[nd as usize];
                }
                checked += 1;
            }
        }
        eprintln!(
            "{} tolerances, {sizeable} above a quarter of the top skin {:.3e}; {checked} corner placements",
            tols.len(),
            c.top
        );
    }
}

/// `orient3d` (4 points) or `insphere` (5) in plain floating point on coordinates, by nalgebra's
/// determinants: an implementation independent of the predicates'.
fn predicate_f64(q: &[[f64; 3]]) -> f64 {
    let last = q[q.len() - 1];
    let d: Vec<[f64; 3]> = q[..q.len() - 1]
        .iter()
        .map(|p| [p[0] - last[0], p[1] - last[1], p[2] - last[2]])
        .collect();
    if q.len() == 4 {
        nalgebra::Matrix3::from_fn(|i, j| d[i][j]).determinant()
    } else {
        nalgebra::Matrix4::from_fn(|i, j| {
            if j < 3 {
                d[i][j]
            } else {
                d[i][0] * d[i][0] + d[i][1] * d[i][1] + d[i][2] * d[i][2]
            }
        })
        .determinant()
    }
}

/// The gradient enclosures behind the tolerances contain the true gradient: at the reference and at
/// random placements within the top skin (corners and interior), the central difference of the
/// predicate's determinant (exact for these polynomials, of degree 2 in each coordinate, up to
/// rounding) is within each component's enclosure. A wrong cofactor or sign in the enclosure (the
/// tolerance would then promise more than the predicate keeps) fails here.
#[test]
fn gradient_enclosures_contain_the_true_gradient() {
    let (lat, lb, _) = lattice(6, 6, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let jittered = jitter(&lat, lb, 0.05, &mut rng);
    let (rp, rb) = random_points(300, 6);
    let mut checked = 0;
    for (pts, b) in [(rp, rb), (jittered, lb)] {
        let t = PeriodicDelaunay::build(&pts, b).unwrap();
        let c = t.certificate(pts.clone());
        let f = t.frame(pts.clone());
        for (ti, k, q) in certified_predicates(&t, &c) {
            let enc = f.gradient_enclosure(&q, c.top);
            assert_eq!(enc.len(), q.len());
            let base: Vec<[f64; 3]> = q.iter().map(|&im| f.coord(im)).collect();
            for trial in 0..3 {
                // The reference, a random corner of the top box, a random interior placement.
                let placed: Vec<[f64; 3]> = base
                    .iter()
                    .map(|p| {
                        p.map(|x| match trial {
                            0 => x,
                            1 => x + if rng.random_bool(0.5) { c.top } else { -c.top },
                            _ => x + rng.random_range(-c.top..c.top),
                        })
                    })
                    .collect();
                let scale: f64 = placed
                    .iter()
                    .flatten()
                    .map(|x| (x - placed[0][0]).abs())
                    .fold(1.0, f64::max);
                let h = 0.1;
                for m in 0..q.len() {
                    for d in 0..3 {
                        let mut plus = placed.clone();
                        let mut minus = placed.clone();
                        plus[m][d] += h;
                        minus[m][d] -= h;
                        let g = (predicate_f64(&plus) - predicate_f64(&minus)) / (2.0 * h);
                        let (v, e) = enc[m][d];
                        // Rounding of the difference quotient: a few ulps of the largest term.
                        let slack = 1e-11 * scale.powi(q.len() as i32);
                        assert!(
                            (g - v).abs() <= e + slack,
                            "tetrahedron {ti} predicate {k}, point {m} coordinate {d}: gradient {g} \
                             outside {v} +- {e}"
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    eprintln!("{checked} gradient components inside their enclosures");
}

/// Whether predicate `k` of the points `q` (an orientation for `k = 4`, else an in-sphere test) keeps
/// its certified sign (positive orientation, locally Delaunay face) with every coordinate of every node
/// among them moved from `f.base` by `tol` (less a relative 1e-9) against the sign of the gradient
/// there: the corner of the `tol` box that drives the value to 0 fastest, to first order. A node that
/// appears as two of the points (periodic images) moves by the sign of their gradients' sum. `f.base`
/// is restored.
fn holds_at_the_adversarial_corner(f: &mut Frame, q: &[Image], k: usize, tol: f64) -> bool {
    let want = if k == 4 { 1 } else { -1 };
    let g: Vec<[f64; 3]> = f
        .gradient_enclosure(q, 0.0)
        .iter()
        .map(|x| x.map(|y| y.0))
        .collect();
    let mut by_node: std::collections::BTreeMap<u32, [f64; 3]> = Default::default();
    for (im, gi) in q.iter().zip(&g) {
        let e = by_node.entry(im.0).or_insert([0.0; 3]);
        for d in 0..3 {
            e[d] += gi[d];
        }
    }
    let at: Vec<(u32, Vec3)> = by_node
        .keys()
        .map(|&nd| (nd, f.base.to_mut()[nd as usize]))
        .collect();
    for (&nd, gn) in &by_node {
        let p = f.base.to_mut()[nd as usize];
        f.base.to_mut()[nd as usize] =
            [0, 1, 2].map(|d| p[d] - want as f64 * gn[d].signum() * tol * (1.0 - 1e-9));
    }
    let sign = exact_sign(f, q);
    for (nd, p) in at {
        f.base.to_mut()[nd as usize] = p;
    }
    sign == want
}

/// Every tolerance survives the worst placement to first order: each coordinate of each point moved by
/// the tolerance against the sign of the predicate's gradient there (the corner that drives the value
/// to 0 fastest), the exact sign is unchanged. Random corners (above) rarely find that corner.
#[test]
fn certificate_tolerances_hold_at_the_adversarial_corner() {
    let (lat, lb, _) = lattice(6, 6, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut checked = 0;
    for amp in [0.01, 0.05] {
        let jittered = jitter(&lat, lb, amp, &mut rng);
        let (rp, rb) = random_points(300, 7);
        for (pts, b) in [(rp, rb), (jittered, lb)] {
            let t = PeriodicDelaunay::build(&pts, b).unwrap();
            let c = t.certificate(pts.clone());
            let mut f = t.frame(pts.clone());
            for (ti, k, q) in certified_predicates(&t, &c) {
                let tol = f64::from(c.tol[ti][k]);
                assert!(
                    holds_at_the_adversarial_corner(&mut f, &q, k, tol),
                    "tetrahedron {ti} predicate {k} tolerance {tol}"
                );
                checked += 1;
            }
        }
    }
    eprintln!("{checked} adversarial corners");
}

/// Renewing the certificate of some nodes only (`rereference`: their references moved, their
/// tetrahedra recertified) gives exactly the certificate computed from scratch at the mixed reference
/// (the moved nodes at their new positions, the others at their old ones): every tolerance, minimum
/// and incidence list equal. So the partial renewal is as sound as a whole one.
#[test]
fn rereferencing_some_nodes_equals_a_certificate_of_the_mixed_reference() {
    let (lat, lb, _) = lattice(6, 6, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let pts = jitter(&lat, lb, 0.05, &mut rng);
    let t = PeriodicDelaunay::build(&pts, lb).unwrap();
    let mut c = t.certificate(pts.clone());
    let mut mixed = pts.clone();
    for round in 0..3 {
        let nodes: Vec<u32> = (0..pts.len() as u32)
            .filter(|_| rng.random_bool(0.1))
            .collect();
        let moved: Vec<Vec3> = mixed
            .iter()
            .map(|p| p.map(|x| x + rng.random_range(-0.003..0.003)))
            .collect();
        let recertified = t.rereference(&mut c, &nodes, |i| moved[i]).unwrap();
        for &i in &nodes {
            mixed[i as usize] = moved[i as usize];
        }
        assert!(recertified > 0 && recertified < t.tetrahedra().len());
        let fresh = t.certificate(mixed.clone());
        assert!(
            c == fresh,
            "round {round}: the rereferenced certificate differs"
        );
    }
    // A node out of range changes nothing.
    let before = c.clone();
    assert!(t
        .rereference(&mut c, &[pts.len() as u32], |i| pts[i])
        .is_none());
    assert!(c == before);
}

/// A whole certificate computes its faces' tolerances a few thousand at a time (not from one list of
/// all of them): on a triangulation with more faces than one batch, it equals the certificate made by
/// recertifying the tetrahedra a few hundred at a time (each well within one batch).
#[test]
fn a_whole_certificate_equals_one_recertified_in_small_batches() {
    let (lat, lb, _) = lattice(10, 12, 3, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let pts = jitter(&lat, lb, 0.05, &mut rng);
    let t = PeriodicDelaunay::build(&pts, lb).unwrap();
    let n_t = t.tetrahedra().len();
    assert!(n_t > 3000, "{n_t} tetrahedra: more faces than one batch");
    let whole = t.certificate(pts.clone());
    let mut batched = whole.clone();
    for x in batched.tol.iter_mut() {
        *x = [Tol::ZERO; 5];
    }
    let all: Vec<u32> = (0..n_t as u32).collect();
    for batch in all.chunks(300) {
        t.recertify(&mut batched, batch);
    }
    assert!(batched == whole, "the batched certificate differs");
    assert!(
        whole
            .tol
            .iter()
            .flatten()
            .filter(|&&x| x > Tol::ZERO)
            .count()
            > 4 * n_t
    );
}

/// A whole renewal that keeps lowered tolerances (`renew`) keeps only what the move of the reference
/// leaves sound: a kept tolerance's box at the new reference lies inside the old one's (each point's
/// move plus the new tolerance at most the old tolerance), and it holds at the adversarial corner
/// around the new reference (as in `certificate_tolerances_hold_at_the_adversarial_corner`); every
/// other tolerance is the one a new certificate computes there, and the minima and incidences are
/// those of the tolerances. Some are kept (nodes that did not move, or moved little), some recomputed.
#[test]
fn a_renewal_keeps_only_what_the_move_of_the_reference_leaves_sound() {
    let (lat, lb, _) = lattice(6, 6, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let pts = jitter(&lat, lb, 0.05, &mut rng);
    let t = PeriodicDelaunay::build(&pts, lb).unwrap();
    let old = t.certificate(pts.clone());
    let moved: Vec<Vec3> = pts
        .iter()
        .map(|p| match rng.random_range(0..3) {
            0 => *p,
            1 => p.map(|x| x + rng.random_range(-0.0005..0.0005)),
            _ => p.map(|x| x + rng.random_range(-0.004..0.004)),
        })
        .collect();
    let mut c = old.clone();
    t.renew(&mut c, moved.clone());
    let fresh = t.certificate(moved.clone());
    assert!(c.reference == moved && c.top == fresh.top);
    let mut indexed = c.clone();
    t.recertify(&mut indexed, &[]);
    assert!(
        indexed == c,
        "minima or incidences not those of the tolerances"
    );
    let mut f = t.frame(moved.clone());
    let (mut kept, mut computed) = (0, 0);
    for (ti, v) in t.tetrahedra().rows().enumerate() {
        let rv = [v[1], v[0], v[2], v[3]];
        for k in 0..5 {
            let tol = f64::from(c.tol[ti][k]);
            if c.tol[ti][k] == fresh.tol[ti][k] {
                computed += 1;
                continue;
            }
            kept += 1;
            let was = f64::from(old.tol[ti][k]);
            let q: Vec<Image> = if k == 4 {
                rv.to_vec()
            } else {
                vec![rv[0], rv[1], rv[2], rv[3], t.opposite(ti, k).unwrap()]
            };
            for im in &q {
                let (a, b) = (moved[im.0 as usize], pts[im.0 as usize]);
                let d = (0..3).map(|x| (a[x] - b[x]).abs()).fold(0.0, f64::max);
                assert!(
                    d + tol <= was,
                    "tetrahedron {ti} predicate {k}: moved {d} + kept {tol} > old {was}"
                );
            }
            assert!(
                holds_at_the_adversarial_corner(&mut f, &q, k, tol),
                "tetrahedron {ti} predicate {k}"
            );
        }
    }
    eprintln!("{kept} kept, {computed} computed");
    assert!(
        kept > 100 && computed > 100,
        "{kept} kept, {computed} computed"
    );
}

/// The tolerance is not wildly pessimistic: a predicate whose sign flips when its points move by `x`
/// at a random corner has a tolerance below `x` (trivially) and, for most, above `x / 1000`.
#[test]
fn certificate_tolerances_are_within_three_orders_of_the_true_margin() {
    let (pts, b) = random_points(300, 8);
    let t = PeriodicDelaunay::build(&pts, b).unwrap();
    let c = t.certificate(pts.clone());
    let mut f = t.frame(pts.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut found, mut close) = (0, 0);
    for (ti, v) in t.tetrahedra().rows().enumerate() {
        let rv = [v[1], v[0], v[2], v[3]];
        let e = t.opposite(ti, 0).unwrap();
        let q = [rv[0], rv[1], rv[2], rv[3], e];
        let tol = f64::from(c.tol[ti][0]);
        if tol == 0.0 || tol >= c.top {
            continue;
        }
        // Smallest corner displacement (on a geometric ladder) that flips the sign, if any.
        let dir: Vec<[f64; 3]> = (0..5)
            .map(|_| [0, 1, 2].map(|_| if rng.random_bool(0.5) { 1.0 } else { -1.0 }))
            .collect();
        let mut x = tol;
        while x < 1.0 {
            for (m, im) in q.iter().enumerate() {
                let p = pts[im.0 as usize];
                f.base.to_mut()[im.0 as usize] = [0, 1, 2].map(|d| p[d] + x * dir[m][d]);
            }
            let s = f.insphere(q);
            for im in &q {
                f.base.to_mut()[im.0 as usize] = pts[im.0 as usize];
            }
            if s != -1 {
                found += 1;
                if tol > x / 1000.0 {
                    close += 1;
                }
                break;
            }
            x *= 1.5;
        }
    }
    eprintln!("{found} faces flipped by a corner move; tolerance within 1000x for {close}");
    assert!(found > 20);
    assert!(close * 10 >= found * 9, "{close} of {found}");
}

// ---------------------------------------------------------------------------------------------
// Incremental insertion and removal.

fn fresh_with_lz(pts: &[Vec3], b: PeriodicBox, gap: f64, lz: f64) -> PeriodicDelaunay {
    PeriodicDelaunay::build_with(pts, b, &Options { gap, lz: Some(lz) }).unwrap()
}

/// Removing nodes one at a time (star replaced by the local Delaunay triangulation of its link) and
/// inserting nodes (Bowyer–Watson cavity) give exactly the triangulation a fresh build of the new point
/// set gives, with the same z period: on random points, and on the exactly degenerate lattice, where
/// the tie-break decides (the index order is kept by the compaction, so the perturbation is the
/// same).
#[test]
fn insert_and_remove_node_equal_a_fresh_build() {
    let (rp, rb) = random_points(500, 21);
    let (lp, lb, _) = lattice(8, 10, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for (pts, b) in [(rp, rb), (lp, lb)] {
        let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
        let (gap, lz) = (t.gap(), t.lz());
        let mut cur = pts.clone();
        let mut ok = 0;
        for round in 0..12 {
            // Remove one node.
            let v = rng.random_range(0..cur.len());
            t.remove_node(v as u32)
                .unwrap_or_else(|e| panic!("round {round}: remove {v}: {e:?}"));
            let mut keep = vec![true; cur.len()];
            keep[v] = false;
            t.compact_nodes(&keep).unwrap();
            cur.remove(v);
            let fresh = fresh_with_lz(&cur, b, gap, lz);
            assert_eq!(
                t.edges(),
                fresh.edges(),
                "round {round}: after removing {v}"
            );
            assert_eq!(t.tetrahedra().len(), fresh.tetrahedra().len());
            t.validate(&cur)
                .unwrap_or_else(|e| panic!("round {round}: {e}"));
            // Insert one node near an existing one (as a division does), appended.
            let near = cur[rng.random_range(0..cur.len())];
            let p = b
                .wrap([
                    near[0] + rng.random_range(-0.05..0.05),
                    near[1] + rng.random_range(-0.05..0.05),
                    near[2] + rng.random_range(-0.05..0.05),
                ])
                .0;
            t.insert_node(cur.len() as u32, p)
                .unwrap_or_else(|e| panic!("round {round}: insert: {e:?}"));
            cur.push(p);
            let fresh = fresh_with_lz(&cur, b, gap, lz);
            assert_eq!(
                t.edges(),
                fresh.edges(),
                "round {round}: after inserting at {p:?}"
            );
            t.validate(&cur)
                .unwrap_or_else(|e| panic!("round {round}: {e}"));
            ok += 1;
        }
        assert_eq!(ok, 12);
    }
}

/// A removed node's index can take a new node (a division's first daughter takes its parent's index);
/// the result equals a fresh build.
#[test]
fn reinsert_at_a_removed_index_equals_a_fresh_build() {
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let (gap, lz) = (t.gap(), t.lz());
    let mut cur = pts.clone();
    for v in [5usize, 87, 170, 250] {
        t.remove_node(v as u32).unwrap();
        let p = b
            .wrap([cur[v][0] + 0.04, cur[v][1] - 0.03, cur[v][2] + 0.02])
            .0;
        t.insert_node(v as u32, p).unwrap();
        cur[v] = p;
        let fresh = fresh_with_lz(&cur, b, gap, lz);
        assert_eq!(t.edges(), fresh.edges(), "node {v}");
        t.validate(&cur).unwrap();
    }
}

#[test]
fn coplanar_layers_are_repaired_by_4_4_flips_not_rebuilt() {
    // Points in three exactly planar layers (as the pinned epithelium of the fixed-geometry scenes),
    // moving within their planes: the flips needed there meet four coplanar points (the segment between
    // two apexes crosses an edge of the shared face exactly), which only a 4-4 flip resolves. Every step
    // must be repaired in place, and the result must be exactly Delaunay and the fresh build's. (Without
    // the 4-4 flip only 27 of these 200 steps were repaired, the others rebuilt. With moves of 0.02 per
    // step, 3 of 200 still rebuild: a tetrahedron inverts where the in-plane edge to flip has more than
    // four tetrahedra.)
    let mut rng = ChaCha8Rng::seed_from_u64(44);
    let b = PeriodicBox::new(6.0, 6.0);
    let layer = [0.0, 0.75, 1.5];
    let mut pts: Vec<Vec3> = (0..3 * 36)
        .map(|i| {
            [
                rng.random_range(0.0..6.0),
                rng.random_range(0.0..6.0),
                layer[i % 3],
            ]
        })
        .collect();
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let (mut repaired, mut rebuilt) = (0, Vec::new());
    for step in 0..200 {
        let new: Vec<Vec3> = pts
            .iter()
            .map(|p| {
                b.wrap([
                    p[0] + rng.random_range(-0.01..0.01),
                    p[1] + rng.random_range(-0.01..0.01),
                    p[2],
                ])
                .0
            })
            .collect();
        match t.update(&new).unwrap() {
            UpdateOutcome::Kept => {}
            UpdateOutcome::Repaired { .. } => repaired += 1,
            UpdateOutcome::Rebuilt(r) => rebuilt.push((step, r)),
        }
        t.validate(&new)
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        let gap = t.lz() - 1.5;
        let (fresh, lz) = fresh_edges(&new, b, gap);
        assert!((lz - t.lz()).abs() < 1e-9);
        assert_eq!(fresh, t.edges(), "step {step}");
        pts = new;
    }
    assert!(repaired > 50, "{repaired} repaired");
    assert!(rebuilt.is_empty(), "rebuilt at {rebuilt:?}");
}

/// The certificate's shortcuts (nothing looked at when no node moved as far as the smallest tolerance
/// around it; only the tetrahedra of the nodes that did, when they are few) select exactly what looking
/// at every tetrahedron selects, for moves of a few nodes by amounts around their tolerances, of many,
/// and after recertifying a repaired region.
#[test]
fn certificate_shortcuts_select_what_the_full_scan_selects() {
    let (lat, b, _) = lattice(8, 10, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    // A perturbed lattice, and a rectangular grid (the eight corners of every cell are cospherical)
    // perturbed but for its half x < 4, left exact: degenerate predicates, of tolerance 0, watched
    // whatever the motion.
    let jittered = jitter(&lat, b, 0.1, &mut rng);
    let ny = (b.ly / 0.9).floor() as usize;
    let grid: Vec<Vec3> = (0..8 * ny * 4)
        .map(|n| {
            let (i, j, k) = (n % 8, (n / 8) % ny, n / (8 * ny));
            [i as f64 + 0.5, j as f64 * 0.9 + 0.25, k as f64 * 0.75]
        })
        .collect();
    let partly: Vec<Vec3> = grid
        .iter()
        .zip(jitter(&grid, b, 0.1, &mut rng))
        .map(|(p, q)| if p[0] < 4.0 { *p } else { q })
        .collect();
    for (set, pts) in [("perturbed", jittered), ("partly exact", partly)] {
        let t = PeriodicDelaunay::build(&pts, b).unwrap();
        let mut c = t.certificate(pts.clone());
        let degenerate = c.tol.iter().flatten().filter(|&&x| x == Tol::ZERO).count();
        let (mut d, mut dm, mut a, mut z) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut seen = [0usize; 3];
        for round in 0..400 {
            if round == 200 {
                // Recertify a region (as after a repair): the node minima and incidences follow.
                let slots: Vec<u32> = (0..t.tetrahedra().len() as u32).step_by(7).collect();
                t.recertify(&mut c, &slots);
            }
            let movers = [0, 1, 2, 5, 40, 320][round % 6];
            let scale = c.top * [0.01, 0.3, 0.8, 1.0, 1.5][round % 5];
            let mut cur = pts.clone();
            for _ in 0..movers {
                let i = rng.random_range(0..cur.len());
                for x in cur[i].iter_mut() {
                    *x += rng.random_range(-scale..scale);
                }
            }
            let (s1, scan, _) = c.select(&t, |i| cur[i], &mut d, &mut dm, &mut a).unwrap();
            let (s2, full, _) = c
                .select_scan(&t, |i| cur[i], &mut d, &mut dm, &mut z, false)
                .unwrap();
            assert_eq!(full, Scan::Full);
            seen[scan as usize] += 1;
            a.sort_unstable();
            z.sort_unstable();
            assert_eq!(s1, s2, "{set}, round {round}");
            assert_eq!(a, z, "{set}, round {round}: {movers} nodes moved, {scan:?}");
        }
        eprintln!("{set}: {degenerate} degenerate predicates, paths taken {seen:?}");
        if degenerate == 0 {
            // Every path was taken.
            assert!(seen.iter().all(|&n| n >= 10), "{set}: {seen:?}");
        } else {
            // Degenerate predicates are always selected, so some tetrahedra are always looked at; the
            // local path still serves the small moves.
            assert_eq!(seen[Scan::Nothing as usize], 0, "{set}: {seen:?}");
            assert!(
                seen[Scan::Local as usize] >= 10 && seen[Scan::Full as usize] >= 10,
                "{set}: {seen:?}"
            );
        }
    }
}

/// After a repair, a certificate whose incidences were updated in place (`recertify_changed`: the
/// changed tetrahedra listed as `fresh`, node minima lowered) selects exactly what the same certificate
/// with its incidences recomputed in full (`recertify`) selects, and what looking at every tetrahedron
/// selects, for moves of a few nodes to many around their tolerances. The repair's new tetrahedra
/// include slots beyond the old count, which no node's incidence list names: a selection that did not
/// look at the fresh ones would miss their predicates (and it fails so, as it does with the node minima
/// not lowered). Then renewing the references of those slots' vertices recomputes their tolerances too:
/// the result is the certificate computed from scratch at the mixed reference.
#[test]
fn a_repaired_certificate_updated_in_place_selects_what_a_recomputed_one_does() {
    let (lat, b, _) = lattice(8, 10, 2, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let pts = jitter(&lat, b, 0.1, &mut rng);
    let mut t = PeriodicDelaunay::build(&pts, b).unwrap();
    let n_t0 = t.tetrahedra().len();
    // A few nodes moved far enough to break faces around them, repaired by flips from every face (the
    // unbroken ones are skipped); the others stay, so that the selections below are local. The first
    // such move (of increasing size) whose repair appends a slot is taken.
    let seeds: Vec<(u32, u8)> = (0..n_t0 as u32)
        .flat_map(|x| (0..4u8).map(move |k| (x, k)))
        .collect();
    let ws = vec![[0, 0]; pts.len()];
    let found = (0..200).find_map(|attempt| {
        let mut moved = t.positions().to_vec();
        for _ in 0..6 {
            let i = rng.random_range(0..moved.len());
            for x in moved[i].iter_mut() {
                *x += rng.random_range(-1.0..1.0) * (0.05 + 0.002 * attempt as f64);
            }
        }
        let mut tried = t.clone();
        let rep = tried
            .repair_mapped(&t.frame(moved.clone()), &ws, &seeds)
            .ok()?;
        let appended = rep.changed.iter().any(|&x| x as usize >= n_t0);
        (rep.flips > 0 && appended).then_some((tried, rep, moved))
    });
    let (repaired, rep, moved) =
        found.expect("no move of up to 0.45 gave a repair appending a slot");
    // The certificate before the repair, at the moved positions (where the repair makes the
    // triangulation Delaunay, so that the changed tetrahedra are certified, not merely watched).
    let c0 = t.certificate(moved.clone());
    t = repaired;
    let (mut updated, mut recomputed) = (c0.clone(), c0.clone());
    t.recertify_changed(&mut updated, &rep.changed);
    t.recertify(&mut recomputed, &rep.changed);
    assert_eq!(updated.tol, recomputed.tol);
    let (mut d, mut dm) = (Vec::new(), Vec::new());
    let (mut a, mut z, mut w) = (Vec::new(), Vec::new(), Vec::new());
    let mut local = 0;
    for round in 0..300 {
        let movers = [0, 1, 3, 10, 40][round % 5];
        let scale = updated.top * [0.3, 0.8, 1.0, 1.5][round % 4];
        let mut cur = moved.clone();
        for _ in 0..movers {
            let i = rng.random_range(0..cur.len());
            for x in cur[i].iter_mut() {
                *x += rng.random_range(-scale..scale);
            }
        }
        if round % 5 == 0 {
            // One vertex of a changed tetrahedron, alone, by about that tetrahedron's smallest
            // tolerance: hot through that tetrahedron only (its node minimum must have followed).
            let x = rep.changed[rng.random_range(0..rep.changed.len())] as usize;
            let (i, _) = t.tetrahedra().get(x, rng.random_range(0..4));
            let m = (0..5)
                .map(|k| updated.tol[x][k].get())
                .fold(f32::INFINITY, f32::min) as f64;
            for c in cur[i as usize].iter_mut() {
                *c +=
                    m * rng.random_range(0.9..1.6) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            }
        }
        let (_, scan, _) = updated
            .select(&t, |i| cur[i], &mut d, &mut dm, &mut a)
            .unwrap();
        recomputed.select(&t, |i| cur[i], &mut d, &mut dm, &mut z);
        updated.select_scan(&t, |i| cur[i], &mut d, &mut dm, &mut w, false);
        local += (scan == Scan::Local) as usize;
        for v in [&mut a, &mut z, &mut w] {
            v.sort_unstable();
            v.dedup();
        }
        assert_eq!(
            a, w,
            "round {round}: the updated certificate's shortcut differs from its full scan"
        );
        assert_eq!(
            a, z,
            "round {round}: updated and recomputed certificates select differently"
        );
    }
    assert!(local >= 50, "only {local} selections took the local path");
    // Renewing some nodes' references (vertices of changed tetrahedra among them) on the updated
    // certificate recertifies every tetrahedron they now have, the changed ones the incidence lists do
    // not name included: the result is the certificate computed from scratch at the mixed reference.
    // The vertices of the appended slots, which no incidence list names.
    let mut nodes: Vec<u32> = rep
        .changed
        .iter()
        .filter(|&&x| x as usize >= n_t0)
        .flat_map(|&x| t.tetrahedra().row(x as usize).map(|v| v.0))
        .collect();
    nodes.extend([0, 17, 40]);
    nodes.sort_unstable();
    nodes.dedup();
    // Each node by its own offset (a common one would change no predicate: they are translation
    // invariant).
    let shifted: Vec<Vec3> = moved
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let f = |m: usize, s: f64| s * ((i % m) as f64 - 0.5 * (m - 1) as f64);
            [p[0] + f(5, 4e-3), p[1] + f(3, -5e-3), p[2] + f(7, 3e-3)]
        })
        .collect();
    // The appended slots' tolerances poisoned first: whatever is not recomputed shows (a tolerance
    // often sits at the top-skin cap at either reference, where a stale one would pass unnoticed).
    for &x in rep.changed.iter().filter(|&&x| x as usize >= n_t0) {
        updated.tol[x as usize] = [Tol::down(0.123); 5];
    }
    t.rereference(&mut updated, &nodes, |i| shifted[i]).unwrap();
    let mut mixed = moved.clone();
    for &i in &nodes {
        mixed[i as usize] = shifted[i as usize];
    }
    assert!(
        updated == t.certificate(mixed),
        "the rereferenced certificate differs from a fresh one"
    );
}

/// The faces' tolerances computed two at a time (`Frame::insphere_tolerances`, what a certificate
/// uses) are those of `Frame::insphere_tolerance`, bit for bit, whatever the pairing: on random points,
/// a jittered lattice and the exact lattice, and on quintuples that are no faces at all (random ones,
/// and a tetrahedron's vertex against its own sphere: no certain sign), paired in every order.
#[test]
fn side_by_side_tolerances_equal_the_single_ones() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (lat, lb, _) = lattice(6, 6, 2, 1);
    let jittered = jitter(&lat, lb, 0.05, &mut rng);
    let (rp, rb) = random_points(200, 6);
    let mut compared = (0usize, 0usize);
    for (pts, b) in [(rp, rb), (jittered, lb), (lat, lb)] {
        let t = PeriodicDelaunay::build(&pts, b).unwrap();
        let f = t.frame(pts.clone());
        let top = 0.02 * t.spacing();
        let mut qs: Vec<[Image; 5]> = Vec::new();
        for (ti, v) in t.tetrahedra().rows().enumerate() {
            for k in 0..4 {
                qs.push([v[1], v[0], v[2], v[3], t.opposite(ti, k).unwrap()]);
            }
            if ti % 8 == 0 {
                // A vertex on its own sphere: the value is exactly 0, no sign is certain.
                qs.push([v[1], v[0], v[2], v[3], v[ti % 4]]);
            }
        }
        // Random quintuples of nearby images too.
        let n = pts.len() as u32;
        for _ in 0..400 {
            let q = [0; 5].map(|_| {
                (
                    rng.random_range(0..n),
                    [0, 1, 2].map(|_| rng.random_range(0..=1)),
                )
            });
            qs.push(q);
        }
        for w in qs.windows(2).step_by(1) {
            let pair = [w[0], w[1]];
            let got = f.insphere_tolerances(&pair, top);
            for l in 0..2 {
                let want = f.insphere_tolerance(pair[l], top);
                assert_eq!(
                    got[l].map(|(s, x)| (s, x.to_bits())),
                    want.map(|(s, x)| (s, x.to_bits())),
                    "{:?}",
                    pair[l]
                );
                match want {
                    Some(_) => compared.0 += 1,
                    None => compared.1 += 1,
                }
            }
        }
    }
    // Both outcomes exercised: certain signs with a tolerance, and uncertain ones (the lattice's ties).
    assert!(compared.0 > 10_000 && compared.1 > 100, "{compared:?}");
}

/// The 16-bit tolerances: `down` never above the value, `up` never below, each within 2^-7 of it
/// (relative) over `f32`'s range; zero, negative and NaN handled as the selection needs (a degenerate
/// tolerance stays 0, a displacement that is not a number reaches every tolerance).
#[test]
fn sixteen_bit_tolerances_round_the_right_way() {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    for _ in 0..100_000 {
        let x = 10f64.powf(rng.random_range(-30.0..30.0));
        let (d, u) = (f64::from(Tol::down(x)), f64::from(Tol::up(x)));
        assert!(d <= x && x <= u, "{x}: {d} {u}");
        assert!(d > 0.0 && (x - d) / x < 1.0 / 128.0, "{x}: {d}");
        assert!((u - x) / x < 1.0 / 128.0, "{x}: {u}");
        assert!(Tol::down(x) <= Tol::up(x));
        assert!(Tol::down(x) >= Tol::down(x * 0.99) && Tol::up(x) >= Tol::up(x * 0.99));
    }
    for x in [0.0, -1.0, f64::NAN, -f64::INFINITY] {
        assert_eq!(Tol::down(x), Tol::ZERO, "{x}");
    }
    assert_eq!(Tol::up(0.0), Tol::ZERO);
    for x in [f64::NAN, f64::INFINITY, 1e300, f32::MAX as f64] {
        assert_eq!(Tol::up(x).get(), f32::INFINITY, "{x}");
    }
    // Exact where 8 significant bits hold the value.
    for x in [1.0, 0.5, 0.015625, 3.0, 0.75] {
        assert_eq!((f64::from(Tol::down(x)), f64::from(Tol::up(x))), (x, x));
    }
}
