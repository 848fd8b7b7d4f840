//! Times `PeriodicDelaunay::build` on the epi-bench / bench-qhull random points (profiling aid).
//!
//!     cargo run --release --example build_profile -- [N] [REPS]
use epithelium::delaunay::PeriodicDelaunay;
use epithelium::geometry::PeriodicBox;
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(3);
    let l = (4.0 * n as f64).cbrt();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
    let pts: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            [
                rng.random_range(0.0..l),
                rng.random_range(0.0..l),
                rng.random_range(0.0..l / 4.0),
            ]
        })
        .collect();
    for _ in 0..reps {
        let t = Instant::now();
        let d = PeriodicDelaunay::build(&pts, PeriodicBox::new(l, l)).expect("build");
        let s = t.elapsed().as_secs_f64();
        println!(
            "{n} points: {:.1} ms, {:.0} points/s, {} tetrahedra",
            s * 1e3,
            n as f64 / s,
            d.tetrahedra().len()
        );
    }
}
