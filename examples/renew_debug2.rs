use epithelium::lifecycle::{Proliferation, Turnover};
use epithelium::model::StepOptions;
use epithelium::{new_lattice, LatticeSize, Model, Params};
fn main() {
    let p = Params::default();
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
            renewal: true,
            anoikis: false,
            density_death: false,
        },
        ..Default::default()
    })
    .unwrap();
    for _ in 0..36 {
        m.step(50).unwrap();
        let n = m.len();
        let mut f = vec![[0.0; 3]; n];
        m.forces(&mut f).unwrap();
        let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
        m.curvature(&mut g, &mut a).unwrap();
        let (i, fm) = f
            .iter()
            .enumerate()
            .map(|(i, v)| (i, (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let t = m.tissue();
        let amin = a
            .iter()
            .cloned()
            .filter(|x| *x > 0.0)
            .fold(f64::INFINITY, f64::min);
        let gmax = g.iter().cloned().map(f64::abs).fold(0.0, f64::max);
        println!("t={:.2} max|F|={fm:.1} at node {i} kind {:?} state {:?} G={:.2} A={:.3} | min A={amin:.4} max|G|={gmax:.1} apoptotic={}", t.time(), t.kinds()[i], t.states()[i], g[i], a[i], t.states().iter().filter(|s| **s == epithelium::CellState::Apoptotic).count());
    }
}
