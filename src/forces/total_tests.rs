//! Tests of the kernels together, as the engine calls them: springs + bending on a tissue with ghosts.

use super::bending::{bending_energy, bending_forces, BendingParams};
use super::rest_length::{rest_length, EndState, RestLengthParams};
use super::spring::{spring_energy, spring_forces, SpringParams};
use super::test_support::{fd_forces, lattice_3d, max_abs, perturb, rel_error, translate, System};
use super::NodeKind;
use crate::geometry::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn total_forces(s: &System, rest: &[f64], sp: &SpringParams, bp: &BendingParams) -> Vec<Vec3> {
    let n = s.r.len();
    let (mut g, mut a, mut c) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
    let mut f = vec![[0.0; 3]; n];
    spring_forces(&s.r, &s.bx, &s.kinds, &s.edges, rest, sp, &mut f).unwrap();
    bending_forces(&s.r, &s.bx, &s.tris, bp, &mut g, &mut a, &mut c, &mut f).unwrap();
    f
}

/// Rest lengths from random cell states: some sister pairs in their growth hour, some apoptotic cells.
fn random_rest(s: &System, rng: &mut impl Rng) -> Vec<f64> {
    let kind = |i: usize| NodeKind::from_code(s.kinds[i] as i64).unwrap();
    let apoptotic: Vec<Option<f64>> = (0..s.r.len())
        .map(|i| {
            (kind(i) == NodeKind::Epithelial && rng.random_bool(0.2))
                .then(|| rng.random_range(0.0..0.45))
        })
        .collect();
    let p = RestLengthParams::default();
    s.edges
        .iter()
        .map(|e| {
            let (i, j) = (e.i as usize, e.j as usize);
            let sisters = rng.random_bool(0.1).then(|| rng.random_range(0.0..1.0));
            let end = |k: usize| EndState {
                kind: kind(k),
                apoptosis_time: apoptotic[k],
            };
            rest_length(end(i), end(j), sisters, &p)
        })
        .collect()
}

#[test]
fn cell_forces_are_minus_the_gradient_of_u_s_plus_u_b() {
    let (sp, bp) = (SpringParams::default(), BendingParams::default());
    // Soundness of the comparison: no vertex near G = 0 (where |G|^1.01 has its kink), no edge within
    // reach of the cutoff (where U_s jumps). Take the first seed from 42 on whose configuration satisfies both.
    let sound = |s: &System| {
        let n = s.r.len();
        let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
        super::bending::curvature(&s.r, &s.bx, &s.tris, &mut g, &mut a).unwrap();
        let min_g = (0..n)
            .filter(|&j| a[j] > 0.0)
            .map(|j| g[j].abs())
            .fold(f64::INFINITY, f64::min);
        min_g > 1e-3
            && s.edges.iter().all(|e| {
                let d =
                    crate::geometry::sub(s.bx.image(s.r[e.j as usize], e.shift), s.r[e.i as usize]);
                (crate::geometry::norm(d) - sp.cutoff).abs() > 1e-5
            })
    };
    let (s, mut rng) = (42..)
        .map(|seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut s = lattice_3d(6, 8, 2, 1);
            perturb(&mut s, &mut rng, 0.25);
            (s, rng)
        })
        .find(|(s, _)| sound(s))
        .unwrap();
    let rest = random_rest(&s, &mut rng);
    assert!(
        rest.iter().any(|&x| x < 0.9),
        "the rest-length rules are exercised"
    );
    let f = total_forces(&s, &rest, &sp, &bp);
    let n = s.r.len();
    let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
    let energy = |x: &[Vec3]| {
        spring_energy(x, &s.bx, &s.kinds, &s.edges, &rest, &sp).unwrap()
            + bending_energy(x, &s.bx, &s.tris, &bp, &mut g, &mut a).unwrap()
    };
    let cells: Vec<usize> = (0..n).filter(|&i| s.kinds[i] != 0).collect();
    let fd = fd_forces(&s.r, &cells, 1e-6, energy);
    let err = rel_error(&fd, &f);
    println!(
        "U_s + U_b: rel error {err:.2e} over {} cells (max |F| {:.2})",
        cells.len(),
        max_abs(&f)
    );
    assert!(err <= 1e-6);
}

#[test]
fn published_lattice_is_at_rest_with_bending() {
    let s = lattice_3d(8, 10, 3, 1);
    let f = total_forces(
        &s,
        &vec![1.0; s.edges.len()],
        &SpringParams::default(),
        &BendingParams::default(),
    );
    println!("flat tissue: max |F| {:.1e}", max_abs(&f));
    assert!(max_abs(&f) < 1e-12);
}

#[test]
fn translating_the_tissue_leaves_every_force_unchanged() {
    let (sp, bp) = (SpringParams::default(), BendingParams::default());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut s = lattice_3d(6, 8, 3, 1);
    perturb(&mut s, &mut rng, 0.25);
    let rest = random_rest(&s, &mut rng);
    let f = total_forces(&s, &rest, &sp, &bp);
    let scale = max_abs(&f);
    for t in [[0.5, 0.5, 0.0], [-3.3, 2.9, 1.7], [6.0, 6.9282, 0.0]] {
        let mut m = s.clone();
        translate(&mut m, t);
        let g = total_forces(&m, &rest, &sp, &bp);
        let diff = f
            .iter()
            .zip(&g)
            .flat_map(|(a, b)| (0..3).map(move |d| (a[d] - b[d]).abs()))
            .fold(0.0, f64::max);
        assert!(diff <= 1e-10 * scale, "translation {t:?}: {diff}");
    }
}
