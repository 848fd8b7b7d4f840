//! Timing of one force evaluation (springs + bending). Run in release mode:
//! `cargo test --release -j1 -- --ignored --nocapture timing`.

use super::bending::{bending_forces, BendingParams};
use super::spring::{spring_forces, SpringParams};
use super::test_support::{lattice_3d, perturb};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn time_one(nx: usize, ny: usize, nz: usize, ng: usize) {
    let mut s = lattice_3d(nx, ny, nz, ng);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    perturb(&mut s, &mut rng, 0.1);
    let n = s.r.len();
    let rest = vec![1.0; s.edges.len()];
    let sp = SpringParams::default();
    let bp = BendingParams::default();
    let (mut g, mut a, mut coef) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
    let mut f = vec![[0.0; 3]; n];
    let reps = (2_000_000 / n).clamp(5, 2000);
    let mut best_s = f64::INFINITY;
    let mut best_b = f64::INFINITY;
    let mut sink = 0.0;
    for _ in 0..reps {
        f.iter_mut().for_each(|x| *x = [0.0; 3]);
        let t0 = Instant::now();
        sink += spring_forces(&s.r, &s.bx, &s.kinds, &s.edges, &rest, &sp, &mut f).unwrap();
        let t1 = Instant::now();
        sink +=
            bending_forces(&s.r, &s.bx, &s.tris, &bp, &mut g, &mut a, &mut coef, &mut f).unwrap();
        let t2 = Instant::now();
        best_s = best_s.min((t1 - t0).as_secs_f64());
        best_b = best_b.min((t2 - t1).as_secs_f64());
    }
    println!(
        "[{nx},{ny},{nz},{ng}]: {n} nodes, {} edges, {} surface triangles: springs {:.1} us, bending {:.1} us, \
         total {:.1} us (best of {reps}; sink {sink:.3e})",
        s.edges.len(),
        s.tris.len(),
        best_s * 1e6,
        best_b * 1e6,
        (best_s + best_b) * 1e6
    );
}

#[test]
#[ignore]
fn timing_one_force_evaluation() {
    time_one(12, 14, 3, 1); // 840 nodes, the migration scene
    time_one(100, 200, 3, 1); // 100,000 nodes
}

#[test]
#[ignore]
fn timing_bending_parts() {
    use super::bending::{add_curvature_gradients, angle_sums_and_areas};
    let s = lattice_3d(100, 200, 3, 1);
    let n = s.r.len();
    let (mut g, mut a, coef) = (vec![0.0; n], vec![0.0; n], vec![[0.3, 0.2]; n]);
    let mut f = vec![[0.0; 3]; n];
    let mut b1 = f64::INFINITY;
    let mut b2 = f64::INFINITY;
    for _ in 0..20 {
        let t0 = Instant::now();
        angle_sums_and_areas(&s.r, &s.bx, &s.tris, &mut g, &mut a).unwrap();
        let t1 = Instant::now();
        add_curvature_gradients(&s.r, &s.bx, &s.tris, &coef, &mut f).unwrap();
        let t2 = Instant::now();
        b1 = b1.min((t1 - t0).as_secs_f64());
        b2 = b2.min((t2 - t1).as_secs_f64());
    }
    println!(
        "pass 1 {:.0} us, pass 2 {:.0} us ({} triangles)",
        b1 * 1e6,
        b2 * 1e6,
        s.tris.len()
    );
}
