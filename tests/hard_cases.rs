//! Numerical stability on hard cases (issue 6): each runs forward Euler at the paper's `dt` and asserts an
//! outcome. A step may be refused (`Error::Numerical`, the state unchanged); nothing non-finite may ever
//! enter the state.

use epithelium::lifecycle::Proliferation;
use epithelium::{new_lattice, Error, Kind, LatticeSize, Model, Params, PeriodicBox, Tissue};

fn size(s: [u32; 4]) -> LatticeSize {
    LatticeSize {
        nx: s[0],
        ny: s[1],
        nz: s[2],
        ng: s[3],
    }
}

/// Steps one at a time; a refused step must leave the positions as they were. Returns how many steps
/// were refused.
fn run_checked(m: &mut Model, steps: usize, what: &str) -> usize {
    let mut refused = 0;
    for s in 0..steps {
        let before = m.tissue().positions().to_vec();
        match m.step(1) {
            Ok(()) => {}
            Err(Error::Numerical(_)) => {
                refused += 1;
                assert_eq!(
                    m.tissue().positions(),
                    &before[..],
                    "{what}: step {s} refused but changed"
                );
            }
            Err(e) => panic!("{what}: step {s}: {e}"),
        }
        assert!(
            m.tissue()
                .positions()
                .iter()
                .flatten()
                .all(|x| x.is_finite()),
            "{what}: step {s}: a non-finite position"
        );
    }
    refused
}

fn epithelial_z(m: &Model) -> Vec<f64> {
    let t = m.tissue();
    t.positions()
        .iter()
        .zip(t.kinds())
        .filter(|(_, k)| **k == Kind::Epithelial)
        .map(|(p, _)| p[2])
        .collect()
}

/// A tall spike: one epithelial cell raised by 0.5 CD above the flat sheet is pulled back: after 0.5 h its
/// height above the sheet's mean has fallen at least tenfold (measured: 0.0175 CD), and no step was
/// refused. (Raised by 1 CD it
/// would sit above the ghost layer, 0.74 CD over the sheet, joined to ghosts only, and feel nothing: the
/// model's ghosts are passive. It then stays where it is; anoikis, when on, removes it.)
#[test]
fn a_tall_spike_relaxes() {
    let t = new_lattice(size([8, 10, 2, 1]), [0.0; 3], Params::default(), 1).unwrap();
    let mut m = Model::new(t).unwrap();
    let i = m
        .tissue()
        .kinds()
        .iter()
        .position(|k| *k == Kind::Epithelial)
        .unwrap();
    let mut pos = m.tissue().positions().to_vec();
    pos[i][2] += 0.5;
    m.set_positions(&pos).unwrap();
    m.remesh().unwrap();
    let refused = run_checked(&mut m, 500, "spike");
    assert_eq!(refused, 0);
    let z = epithelial_z(&m);
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let h = m.tissue().positions()[i][2] - mean;
    eprintln!("spike height after 0.5 h: {h:.3e}");
    assert!(h.abs() < 0.05, "spike height {h}");
}

/// Large bending (beta = 40, ten times the paper's): a perturbed sheet still flattens (mean |G| falls)
/// and stays finite.
#[test]
fn large_beta_still_flattens() {
    let p = Params {
        beta: 40.0,
        ..Params::default()
    };
    let t = new_lattice(size([8, 10, 2, 1]), [0.1; 3], p, 2).unwrap();
    let mut m = Model::new(t).unwrap();
    let g0 = mean_abs_g(&m);
    let refused = run_checked(&mut m, 500, "beta 40");
    let g1 = mean_abs_g(&m);
    eprintln!("beta 40: mean |G| {g0:.3e} -> {g1:.3e}, {refused} steps refused");
    assert!(g1 < g0, "mean |G| {g0} -> {g1}");
}

fn mean_abs_g(m: &Model) -> f64 {
    let n = m.len();
    let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
    m.curvature(&mut g, &mut a).unwrap();
    let e: Vec<f64> = m
        .tissue()
        .kinds()
        .iter()
        .zip(&g)
        .filter(|(k, _)| **k == Kind::Epithelial)
        .map(|(_, g)| g.abs())
        .collect();
    e.iter().sum::<f64>() / e.len() as f64
}

/// A compressed tissue: the lattice and its box shrunk to 0.7 in x and y. Its compressed springs relax:
/// the spring energy after 0.3 h is below its start, and nothing went non-finite.
#[test]
fn a_compressed_tissue_relaxes_its_springs() {
    let t = new_lattice(size([8, 10, 2, 1]), [0.05; 3], Params::default(), 3).unwrap();
    let b = t.periodic_box();
    let nb = PeriodicBox::new(0.7 * b.lx, 0.7 * b.ly);
    let pos: Vec<_> = t
        .positions()
        .iter()
        .map(|p| [0.7 * p[0], 0.7 * p[1], p[2]])
        .collect();
    let c = Tissue::new(pos, t.kinds().to_vec(), nb, Params::default(), 3).unwrap();
    let mut m = Model::new(c).unwrap();
    let e0 = m.energies().unwrap();
    let refused = run_checked(&mut m, 300, "compressed");
    let e1 = m.energies().unwrap();
    eprintln!(
        "compressed: spring energy {:.4e} -> {:.4e}, {refused} refused",
        e0.spring, e1.spring
    );
    assert!(e1.spring < e0.spring, "{e0:?} -> {e1:?}");
}

/// Daughters placed very close (division separation 1e-3 instead of 0.1): divisions happen, every step
/// is taken or cleanly refused, nothing goes non-finite.
#[test]
fn very_close_daughters_stay_finite() {
    let p = Params {
        division_separation: 1e-3,
        cycle_min: 0.05,
        cycle_max: 0.1,
        beta: 0.0, // the division itself is the hard part here, not S^E (README, Known problems)
        ..Params::default()
    };
    let t = new_lattice(size([8, 10, 2, 1]), [0.05; 3], p, 4).unwrap();
    let mut m = Model::new(t).unwrap();
    let mut o = *m.options();
    o.turnover.proliferation = Proliferation::All;
    m.set_options(o).unwrap();
    let refused = run_checked(&mut m, 300, "close daughters");
    let e = m.events();
    eprintln!("close daughters: {e:?}, {refused} refused");
    assert!(e.divisions > 0);
}
