use epithelium::lifecycle::{Proliferation, Turnover};
use epithelium::model::StepOptions;
use epithelium::{new_lattice, LatticeSize, Model, Params};
fn main() {
    let t = new_lattice(
        LatticeSize {
            nx: 8,
            ny: 10,
            nz: 2,
            ng: 1,
        },
        [0.0; 3],
        Params::default(),
        1,
    )
    .unwrap();
    let mut m = Model::new(t).unwrap();
    m.set_options(StepOptions {
        turnover: Turnover {
            proliferation: Proliferation::All,
            renewal: true,
            anoikis: false,
            density_death: false,
        },
        ..Default::default()
    })
    .unwrap();
    for _ in 0..16 {
        m.step(100).unwrap();
        let n = m.len();
        let mut f1 = vec![[0.0; 3]; n];
        m.forces(&mut f1).unwrap();
        let s1 = m.surface().len();
        let mut m2_surface = 0;
        let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
        m.curvature(&mut g, &mut a).unwrap();
        let big: Vec<usize> = (0..n).filter(|&i| g[i].abs() > 1.0).collect();
        // fresh remesh
        m.remesh().unwrap();
        let mut f2 = vec![[0.0; 3]; n];
        m.forces(&mut f2).unwrap();
        m2_surface += m.surface().len();
        let d = f1
            .iter()
            .zip(&f2)
            .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        let ne = m
            .tissue()
            .kinds()
            .iter()
            .filter(|k| **k == epithelium::Kind::Epithelial)
            .count();
        println!("t={:.1} force diff after remesh {d:.2e}; surface {s1} -> {m2_surface} (2*epithelial = {}); |G|>1 at {:?}", m.tissue().time(), 2*ne, big);
    }
}
