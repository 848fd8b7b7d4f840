//! Per-step wall time of the [12,14,3,1] tissue relaxing from a 0.1 perturbation (no turnover), and how the
//! connectivity was kept. Run: cargo run --release --example step_cost
use epithelium::{new_lattice, LatticeSize, Model, Params};
fn main() {
    for (size, p) in [
        ([12u32, 14, 3, 1], 0.1),
        ([12, 14, 3, 1], 0.0),
        ([8, 10, 2, 1], 0.0),
    ] {
        let t = new_lattice(
            LatticeSize {
                nx: size[0],
                ny: size[1],
                nz: size[2],
                ng: size[3],
            },
            [p; 3],
            Params::default(),
            1,
        )
        .unwrap();
        let mut m = Model::new(t).unwrap();
        let mut times = Vec::new();
        for _ in 0..200 {
            let t0 = std::time::Instant::now();
            m.step(1).unwrap();
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        times.sort_by(|a, b| a.total_cmp(b));
        println!(
            "{size:?} perturb {p}: {} nodes, step median {:.0} us, p90 {:.0} us; {:?}",
            m.len(),
            times[100],
            times[180],
            m.events()
        );
    }
}
