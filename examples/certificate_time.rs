//! Times a whole skin certificate (`PeriodicDelaunay::certificate`: every tetrahedron's orientation and
//! face tolerances) of perturbed lattices, best of 30, and prints a hash of all tolerances (equal hashes:
//! the same certificate bit for bit; a change that must not alter tolerances keeps it).
//!
//!     cargo run --release --example certificate_time
use epithelium::delaunay::PeriodicDelaunay;
use epithelium::{new_lattice, LatticeSize, Params};
use std::time::Instant;

fn main() {
    println!(
        "certificate_time: {} cores available, one thread used",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    for (nx, ny, nz, p) in [(12, 14, 3, 0.1), (12, 14, 3, 0.02), (8, 10, 2, 0.25)] {
        let size = LatticeSize { nx, ny, nz, ng: 1 };
        let t = new_lattice(size, [p; 3], Params::default(), 5).expect("lattice");
        let tri = PeriodicDelaunay::build(t.positions(), t.periodic_box()).expect("build");
        let reference = tri.positions().to_vec();
        let (mut best, mut hash) = (f64::MAX, 0u64);
        for _ in 0..30 {
            let t0 = Instant::now();
            let c = tri.certificate(reference.clone());
            best = best.min(t0.elapsed().as_secs_f64());
            hash = c.tol.iter().flatten().fold(0xcbf2_9ce4_8422_2325, |h, x| {
                (h ^ x.get().to_bits() as u64).wrapping_mul(0x0100_0000_01b3)
            });
        }
        println!(
            "[{nx},{ny},{nz},1] perturbed {p}: {} tetrahedra, certificate {:.1} us (best of 30), \
             tolerance hash {hash:016x}",
            tri.tetrahedra().len(),
            best * 1e6
        );
    }
}
