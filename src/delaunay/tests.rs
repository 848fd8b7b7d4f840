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

#[test]
fn smoke_random() {
    let (pts, b) = random_points(300, 1);
    let t = PeriodicDelaunay::build(&pts, b).unwrap();
    eprintln!(
        "tets {} edges {} margin {:?}",
        t.tetrahedra().len(),
        t.edges().len(),
        t.margin()
    );
    t.validate(&pts).unwrap();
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

#[test]
fn smoke_lattice() {
    let (pts, b, _) = lattice(8, 10, 2, 1);
    let t = PeriodicDelaunay::build(&pts, b).unwrap();
    eprintln!(
        "tets {} edges {} margin {:?}",
        t.tetrahedra().len(),
        t.edges().len(),
        t.margin()
    );
    t.validate(&pts).unwrap();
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
            base,
            len: [16.0, 16.0, 16.0],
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
        let f = Frame { base, len };
        let mut zeros = 0;
        for it in 0..3000 {
            let o0: [i32; 3] = [0, 1, 2].map(|_| rng.random_range(-1..=1));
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
            let t: [i32; 3] = [0, 1, 2].map(|_| rng.random_range(-3..=3));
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

/// On the lattice, layers are exactly planar and rows exactly collinear in x, also across the x
/// boundary: a layer's points and their x images are coplanar, exactly, for every translate.
#[test]
fn lattice_degeneracies_are_exact_across_the_boundary() {
    let (pts, b, ijk) = lattice(8, 10, 2, 1);
    let f = Frame {
        base: pts,
        len: [b.lx, b.ly, 10.0],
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
        base: sp.clone(),
        len: [16.0, 16.0, 16.0],
    };
    let mut tested = 0;
    for _ in 0..300 {
        let mut idx: Vec<u32> = (0..sp.len() as u32).collect();
        for i in 0..5 {
            let j = rng.random_range(i..idx.len());
            idx.swap(i, j);
        }
        let t: [i32; 3] = [0, 1, 2].map(|_| rng.random_range(-2..=2));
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
