//! What the skin certificate spares, and what a step costs, on the tissues of the relaxation and
//! migration scenes (no turnover). Run: cargo run --release --example skin_profile
use epithelium::{new_lattice, LatticeSize, Model, Params};
use std::time::Instant;
fn main() {
    for (size, pert) in [([8, 10, 2, 1], 0.25), ([12, 14, 3, 1], 0.1)] {
        let t = new_lattice(
            LatticeSize {
                nx: size[0],
                ny: size[1],
                nz: size[2],
                ng: size[3],
            },
            [pert; 3],
            Params::default(),
            1,
        )
        .unwrap();
        let mut m = Model::new(t).unwrap();
        let steps = 2000;
        let t0 = Instant::now();
        m.step(steps).unwrap();
        let el = t0.elapsed().as_secs_f64();
        let s = m.connectivity().check_stats();
        println!(
            "{size:?} pert {pert}: {steps} steps in {el:.2} s ({:.0} us/step); {} checks tested {:.1}% of the \
             predicates ({:.0} per check), {} certificate renewals; events {:?}",
            el / steps as f64 * 1e6,
            s.checks,
            100.0 * s.tested as f64 / s.total as f64,
            s.tested as f64 / s.checks as f64,
            s.renewals,
            m.events()
        );
    }
}
