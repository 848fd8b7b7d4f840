//! Diagnostic for the issue 5 note: how often the epithelial surface S^E of MODEL.md (from the
//! triangulation of all nodes, ghosts included) is not a closed surface on the relaxation lattice.
//! Run: cargo run --release --example surface_holes
use epithelium::{new_lattice, Kind, LatticeSize, Model, Params};
use std::collections::HashMap;
fn open_edges(m: &Model) -> usize {
    let mut c: HashMap<(u32, u32, [i32; 2]), i32> = HashMap::new();
    for t in m.surface() {
        for k in 0..3 {
            let (a, b) = (
                (t.v[k], t.shift[k]),
                (t.v[(k + 1) % 3], t.shift[(k + 1) % 3]),
            );
            let (a, b) = if a.0 <= b.0 { (a, b) } else { (b, a) };
            *c.entry((a.0, b.0, [b.1[0] - a.1[0], b.1[1] - a.1[1]]))
                .or_insert(0) += 1;
        }
    }
    c.values().filter(|&&v| v != 2).count()
}
fn main() {
    for amp in [0.1, 0.25] {
        let mut closed0 = 0;
        let mut closed_end = 0;
        for seed in 1..=20 {
            let t = new_lattice(
                LatticeSize {
                    nx: 8,
                    ny: 10,
                    nz: 2,
                    ng: 1,
                },
                [amp; 3],
                Params::default(),
                seed,
            )
            .unwrap();
            let mut m = Model::new(t).unwrap();
            let e = m
                .tissue()
                .kinds()
                .iter()
                .filter(|k| **k == Kind::Epithelial)
                .count();
            let ok0 = m.surface().len() == 2 * e && open_edges(&m) == 0;
            closed0 += ok0 as usize;
            m.step(500).unwrap();
            let ok1 = m.surface().len() == 2 * e && open_edges(&m) == 0;
            closed_end += ok1 as usize;
        }
        println!("perturbation {amp}: S^E closed in {closed0}/20 tissues at t = 0, {closed_end}/20 at t = 0.5 h");
    }
}
