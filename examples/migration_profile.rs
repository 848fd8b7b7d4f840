//! Diagnostic: runs one variant of a scene with migration regions and prints, at the given times, the
//! epithelium's profile across x in 1 CD bins: cells, mean `A_j` and how many are below `A_crit` (the
//! density-death threshold), mean and spread of the cells' z, the stroma's mean z under them, mean
//! `|G_j|`, apoptotic cells, and the cells per unit of projected area; with the events between times.
//! It shows where the deformable migration tissue goes wrong (README, "Known problems"): the sheet
//! arches up over the proliferative region in a ridge along y (a developable shape: `G_j` stays near 0,
//! so the bending potential on `G` does not resist it), the death region is stretched, and density
//! death stops. With a fourth argument, the displacement bound of a step (`Model::set_max_displacement`,
//! CD; the default is the spring cutoff, 1.5): how the deformable run goes on past the step it refuses.
//! Run: cargo run --release --example migration_profile -- scenes/migration.toml deformable 10,25,33
//!      cargo run --release --example migration_profile -- scenes/migration.toml deformable 40,60,80 1e6
use epithelium::scene::file::Scene;
use epithelium::scene::run::build_model;
use epithelium::tissue::CellState;
use epithelium::Kind;
use std::process::ExitCode;

fn main() -> ExitCode {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 4 && a.len() != 5 {
        eprintln!(
            "usage: migration_profile SCENE VARIANT T1,T2,... (hours) [MAX_DISPLACEMENT (CD)]"
        );
        return ExitCode::from(2);
    }
    let bound = match a.get(4).map(|s| s.parse::<f64>()) {
        None => None,
        Some(Ok(x)) => Some(x),
        Some(Err(e)) => {
            eprintln!("migration_profile: MAX_DISPLACEMENT `{}`: {e}", a[4]);
            return ExitCode::from(2);
        }
    };
    match run(&a[1], &a[2], &a[3], bound) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("migration_profile: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(path: &str, variant: &str, times: &str, bound: Option<f64>) -> Result<(), String> {
    let times: Vec<f64> = times
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .map_err(|e| format!("time `{s}`: {e}"))
        })
        .collect::<Result<_, _>>()?;
    let scene = Scene::load(std::path::Path::new(path)).map_err(|e| e.to_string())?;
    let v = scene
        .variant(variant)
        .ok_or(format!("{path} has no variant `{variant}`"))?;
    let mut m = build_model(&scene, v, scene.seed).map_err(|e| e.to_string())?;
    if bound.is_some() {
        m.set_max_displacement(bound).map_err(|e| e.to_string())?;
    }
    let a_crit = v.params.critical_area;
    let mut last = m.events();
    for &t_end in &times {
        let steps = ((t_end - m.tissue().time()) / v.params.dt).round().max(0.0) as u64;
        if let Err(e) = m.step(steps) {
            println!("failed before t = {t_end} h: {e}");
            return Ok(());
        }
        let (t, n) = (m.tissue(), m.len());
        let (mut g, mut area) = (vec![0.0; n], vec![0.0; n]);
        m.curvature(&mut g, &mut area).map_err(|e| e.to_string())?;
        let ev = m.events();
        println!(
            "{variant} at t = {:.1} h: {} epithelial cells; since the last time {} divisions, {} \
             apoptosis onsets, {} anoikis removals (A_crit = {a_crit:.3})",
            t.time(),
            (0..n).filter(|&i| t.kinds()[i] == Kind::Epithelial).count(),
            ev.divisions - last.divisions,
            ev.apoptosis_onsets - last.apoptosis_onsets,
            ev.anoikis_removals - last.anoikis_removals,
        );
        last = ev;
        println!(
            "  x bin  cells  mean A  A<crit  mean z   sd z  stroma z  mean|G|  apoptotic  per CD^2"
        );
        let bx = t.periodic_box();
        let bins = bx.lx.round().max(1.0) as usize;
        let bin = |i: usize| ((t.positions()[i][0] / bx.lx * bins as f64) as usize).min(bins - 1);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        for b in 0..bins {
            let cells: Vec<usize> = (0..n)
                .filter(|&i| t.kinds()[i] == Kind::Epithelial && bin(i) == b)
                .collect();
            let stroma: Vec<f64> = (0..n)
                .filter(|&i| t.kinds()[i] == Kind::Stromal && bin(i) == b)
                .map(|i| t.positions()[i][2])
                .collect();
            let z: Vec<f64> = cells.iter().map(|&i| t.positions()[i][2]).collect();
            let mz = mean(&z);
            let sd = mean(&z.iter().map(|x| (x - mz).powi(2)).collect::<Vec<_>>()).sqrt();
            let a: Vec<f64> = cells.iter().map(|&i| area[i]).collect();
            let g: Vec<f64> = cells.iter().map(|&i| g[i].abs()).collect();
            println!(
                "  {b:>5}  {:>5}  {:>6.3}  {:>6}  {mz:>6.3}  {sd:>5.3}  {:>8.3}  {:>7.4}  {:>9}  {:>8.3}",
                cells.len(),
                mean(&a),
                a.iter().filter(|&&x| x > 0.0 && x < a_crit).count(),
                mean(&stroma),
                mean(&g),
                cells
                    .iter()
                    .filter(|&&i| t.states()[i] == CellState::Apoptotic)
                    .count(),
                cells.len() as f64 / (bx.ly * bx.lx / bins as f64),
            );
        }
    }
    Ok(())
}
