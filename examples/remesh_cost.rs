use epithelium::{new_lattice, LatticeSize, Model, Params};
use std::time::Instant;
fn main() {
    for (s, p) in [([8u32, 10, 2, 1], 0.25), ([12, 14, 3, 1], 0.1)] {
        let t = new_lattice(
            LatticeSize {
                nx: s[0],
                ny: s[1],
                nz: s[2],
                ng: s[3],
            },
            [p; 3],
            Params::default(),
            1,
        )
        .unwrap();
        let mut m = Model::new(t).unwrap();
        let mut f = vec![[0.0; 3]; m.len()];
        let n = 50;
        let t0 = Instant::now();
        for _ in 0..n {
            m.remesh().unwrap();
        }
        let remesh = t0.elapsed().as_secs_f64() / n as f64;
        let t0 = Instant::now();
        for _ in 0..n {
            m.forces(&mut f).unwrap();
        }
        let forces = t0.elapsed().as_secs_f64() / n as f64;
        println!(
            "{s:?}: {} nodes, remesh {:.1} us, forces {:.1} us, rounds {:?}",
            m.len(),
            remesh * 1e6,
            forces * 1e6,
            m.connectivity().triangulation().margin()
        );
    }
}
