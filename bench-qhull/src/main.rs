//! Construction time of epithelium's exact periodic Delaunay triangulation against Qhull's (the `qhull`
//! crate 0.4.1) on the same uniform random points in `[0,L)^2 x [0,L/4)`, one point per unit volume, as
//! `epi-bench` draws them (ChaCha8 seeded with the point count).
//!
//! ```text
//! cd bench-qhull && cargo run --release -j1
//! ```
//! Qhull is built with the typed setters (MODEL.md, "Independent triangulators"): `delaunay`,
//! `project_delaunay`, `at_infinity`, `triangulate`, `keep_coplanar`, no axis scaling (`Qh::new_delaunay`
//! rescales the last axis, `Qbb`, and returns a different triangulation on a flat box), and without the
//! temporary file per build (stderr not captured). Qhull is not periodic: it is timed on the points alone
//! and on the points with their eight xy images (3 x 3 copies, a superset of the image cloud a periodic
//! build needs). Tetrahedra are Qhull's lower-Delaunay simplices; the periodic triangulation's count is of
//! the periodic (xy) and gap-closed (z) triangulation, so the counts are not comparable one to one.

use std::time::Instant;

use epithelium::delaunay::PeriodicDelaunay;
use epithelium::{PeriodicBox, Vec3};
use qhull::{Qh, QhBuilder};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The `epi-bench` points: `n` uniform in `[0,L)^2 x [0,L/4)`, `L = (4n)^(1/3)`.
fn points(n: usize) -> (Vec<Vec3>, f64) {
    let l = (4.0 * n as f64).cbrt();
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let p = (0..n)
        .map(|_| {
            [
                rng.random_range(0.0..l),
                rng.random_range(0.0..l),
                rng.random_range(0.0..l / 4.0),
            ]
        })
        .collect();
    (p, l)
}

/// Qhull's Delaunay tetrahedralisation of `pts`; returns the number of tetrahedra.
fn qhull_delaunay(pts: &[Vec3]) -> Result<usize, String> {
    let mut coords: Vec<f64> = pts.iter().flatten().copied().collect();
    let qh = QhBuilder::default()
        .capture_stderr(false)
        .delaunay(true)
        .project_delaunay(true)
        .at_infinity(true)
        .triangulate(true)
        .keep_coplanar(true)
        .build(3, &mut coords)
        .map_err(|e| e.to_string())?;
    Ok(qh
        .simplices()
        .filter(|f| !f.is_sentinel() && !f.upper_delaunay())
        .count())
}

/// Median wall time of `reps` runs of `f` (s) and its last result.
fn timed<T>(reps: usize, mut f: impl FnMut() -> Result<T, String>) -> Result<(f64, T), String> {
    let mut t = Vec::with_capacity(reps);
    let mut last = None;
    for _ in 0..reps {
        let s = Instant::now();
        last = Some(f()?);
        t.push(s.elapsed().as_secs_f64());
    }
    t.sort_by(|a, b| a.total_cmp(b));
    Ok((t[t.len() / 2], last.expect("reps >= 1")))
}

fn run() -> Result<(), String> {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    println!(
        "bench-qhull: {cores} cores available, {profile} build; qhull crate 0.4.1 (typed setters)"
    );
    // MODEL.md's check: on a flat box the shipped `Qh::new_delaunay` (axis rescaling) gives a different
    // tetrahedralisation from the typed-setter build.
    let (p1, _) = points(1_000);
    let shipped = Qh::new_delaunay(p1.iter().copied())
        .map_err(|e| e.to_string())?
        .simplices()
        .filter(|f| !f.is_sentinel() && !f.upper_delaunay())
        .count();
    println!(
        "1000 random points: qhull typed setters {} tetrahedra, Qh::new_delaunay (rescaled) {shipped}",
        qhull_delaunay(&p1)?
    );
    // (points, repetitions, repetitions of the 9x image cloud)
    for (n, reps, reps_images) in [(10_000usize, 5usize, 3usize), (100_000, 3, 1)] {
        let (pts, l) = points(n);
        let mut images = Vec::with_capacity(9 * n);
        for ox in -1..=1 {
            for oy in -1..=1 {
                images.extend(
                    pts.iter()
                        .map(|p| [p[0] + ox as f64 * l, p[1] + oy as f64 * l, p[2]]),
                );
            }
        }
        let bx = PeriodicBox::new(l, l);
        let (te, tets_e) = timed(reps, || {
            PeriodicDelaunay::build(&pts, bx)
                .map(|d| d.tetrahedra().len())
                .map_err(|e| e.to_string())
        })?;
        let (tq, tets_q) = timed(reps, || qhull_delaunay(&pts))?;
        let (ti, tets_i) = timed(reps_images, || qhull_delaunay(&images))?;
        println!("{n} random points, L = {l:.3} (median of {reps}; with images {reps_images}):");
        for (what, t, np, tets) in [
            (
                "epithelium PeriodicDelaunay::build (exact, periodic)",
                te,
                n,
                tets_e,
            ),
            ("qhull, the points", tq, n, tets_q),
            ("qhull, points + 8 xy images", ti, 9 * n, tets_i),
        ] {
            println!(
                "  {what:<52} {:>10.1} ms {:>10.0} points/s  {tets} tetrahedra",
                t * 1e3,
                np as f64 / t
            );
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench-qhull: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
