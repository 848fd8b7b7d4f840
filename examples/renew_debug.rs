use epithelium::lifecycle::{Proliferation, Turnover};
use epithelium::model::StepOptions;
use epithelium::{new_lattice, Kind, LatticeSize, Model, Params};
fn run(beta: f64, renewal: bool, dt: f64) {
    let mut p = Params::default();
    p.beta = beta;
    p.dt = dt;
    let t = new_lattice(
        LatticeSize {
            nx: 8,
            ny: 10,
            nz: 2,
            ng: 1,
        },
        [0.0; 3],
        p,
        1,
    )
    .unwrap();
    let mut m = Model::new(t).unwrap();
    m.set_options(StepOptions {
        turnover: Turnover {
            proliferation: Proliferation::All,
            renewal,
            anoikis: false,
            density_death: false,
        },
        ..Default::default()
    })
    .unwrap();
    let mut fmax_hist = vec![];
    for _ in 0..20 {
        let steps = (0.1 / dt).round() as u64;
        if let Err(e) = m.step(steps) {
            println!("  error {e}");
            break;
        }
        let mut f = vec![[0.0; 3]; m.len()];
        m.forces(&mut f).unwrap();
        let fmax = f
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .fold(0.0, f64::max);
        let t = m.tissue();
        let z: Vec<f64> = t
            .positions()
            .iter()
            .zip(t.kinds())
            .filter(|(_, kk)| **kk == Kind::Epithelial)
            .map(|(p, _)| p[2])
            .collect();
        let zr = z.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - z.iter().cloned().fold(f64::INFINITY, f64::min);
        fmax_hist.push(format!("{:.1}:{:.0}/{:.2}", t.time(), fmax, zr));
    }
    println!(
        "beta={beta} renewal={renewal} dt={dt}: {}",
        fmax_hist.join(" ")
    );
}
fn main() {
    run(0.0, true, 0.001);
    run(4.0, false, 0.001);
    run(4.0, true, 0.0002);
}
