use epithelium::{new_lattice, LatticeSize, Model, Params};
use std::time::Instant;
fn mean_abs_g(m: &Model) -> f64 {
    let n = m.len();
    let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
    m.curvature(&mut g, &mut a).unwrap();
    let v: Vec<f64> = g
        .iter()
        .zip(&a)
        .filter(|(_, a)| **a > 0.0)
        .map(|(g, _)| g.abs())
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}
fn main() {
    let t = new_lattice(
        LatticeSize {
            nx: 8,
            ny: 10,
            nz: 2,
            ng: 1,
        },
        [0.25; 3],
        Params::default(),
        1,
    )
    .unwrap();
    let mut m = Model::new(t).unwrap();
    let t0 = Instant::now();
    println!("t=0 mean|G|={:.4}", mean_abs_g(&m));
    for h in 0..20 {
        m.step(100).unwrap();
        println!(
            "t={:.1} mean|G|={:.5} rebuilds={} elapsed {:.2}s",
            m.tissue().time(),
            mean_abs_g(&m),
            m.events().rebuilds,
            t0.elapsed().as_secs_f64()
        );
        let _ = h;
    }
}
