//! Work-precision benchmark of the time-stepping methods (release mode; not a test).
//!
//! ```text
//! cargo run --release -j1 --bin epi-workprec [-- [--quick] [--duration H] [--out DIR]]
//! ```
//! The relaxation scene (`[8,10,2,1]`, perturbation 0.25, no turnover, seed 1), run for `--duration` hours
//! (default 0.5): a reference solution by RK4 at `dt = 0.001/64`, then every method at several `dt` (fixed
//! steps) or tolerances (adaptive, on the event grid `dt = 0.01`), each timed (the fastest of repeated
//! runs) and compared with the reference at the end time: max and RMS position error over the cells
//! (periodic minimum image), and the error of mean |G|. Writes `workprec.csv` and `workprec.png` (error
//! against wall time, log-log) into `--out` (default `out/workprec`), prints the table, the observed
//! orders of the fixed-step methods, and the fastest method reaching 1e-3 and 1e-5 (max position error).
//! `--quick`: 0.1 h and fewer points (a smoke run). `--beta`, `--alpha`, `--delta` change the bending
//! parameters (`--beta 0`: springs only; `--delta D`: the smoothed bending potential).
//! `--reference METHOD:DT` replaces the reference (a fixed-step method and its `dt`; every method is
//! first order on this model, so forward Euler at a tiny `dt` is the cheapest fine reference), and
//! `--fine` adds finer runs of every method, down to where the 1e-5 targets are reached:
//! `--fine --reference euler:1e-7` is the run of the README's 1e-5 rows (about 15 minutes of one core).
//! `--scene renewing`: the shipped renewing scene's deformable variant (turnover: divisions, renewal
//! apoptosis, anoikis; the cells' triangulation), default 1 h, cells matched by their stable ids; a run
//! whose events differ from the reference's (a cell with no namesake, counted in `unmatched`) reaches no
//! position target. Its adaptive runs step on the paper's event grid `dt = 0.001` (events happen only
//! between event steps); every run's events fall on its own grid, so event times differ by up to a step.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use epithelium::integrate::Method;
use epithelium::io::plot::{Figure, LinePlot, Scale, Series};
use epithelium::io::vtk::write_atomic;
use epithelium::scene::file::Scene;
use epithelium::scene::run::{build_model, sample};
use epithelium::{new_lattice, LatticeSize, Model, Params, Vec3};

const USAGE: &str = "usage: epi-workprec [--quick] [--fine] [--scene relaxation|renewing] \
                     [--duration H] [--out DIR] [--beta B] [--alpha A] [--delta D] \
                     [--reference METHOD:DT]";

/// The paper's step.
const DT_PAPER: f64 = 0.001;
/// Event grid of the adaptive methods (the relaxation scene's sample interval).
const DT_EVENTS_ADAPTIVE: f64 = 0.01;

struct Run {
    method: &'static str,
    /// `dt` for the fixed-step methods, the tolerance for the adaptive ones.
    knob: f64,
    dt: f64,
    force_evals: u64,
    wall: f64,
    max_err: f64,
    rms_err: f64,
    g_err: f64,
    /// Cells of this run or of the reference without a namesake in the other (its events differed).
    lost: usize,
}

struct End {
    pos: Vec<Vec3>,
    cells: Vec<bool>,
    /// Stable ids (cells are matched by id: with turnover the node order differs between runs).
    ids: Vec<u64>,
    events: epithelium::integrate::EventCounts,
    mean_abs_g: f64,
    lx: f64,
    ly: f64,
    force_evals: u64,
}

/// The model parameters (defaults but for `beta` and `alpha`, set by the command line).
static LAW: std::sync::OnceLock<(f64, f64, f64)> = std::sync::OnceLock::new();

/// `--scene renewing`: the shipped renewing scene's deformable variant instead of the relaxation tissue.
static RENEWING: std::sync::OnceLock<bool> = std::sync::OnceLock::new();

const RENEWING_SCENE: &str = include_str!("../../scenes/renewing.toml");

fn model(dt: f64, method: Method) -> Result<Model, String> {
    if *RENEWING.get_or_init(|| false) {
        let scene =
            Scene::parse(RENEWING_SCENE, "scenes/renewing.toml").map_err(|e| e.to_string())?;
        let mut v = scene
            .variants
            .iter()
            .find(|v| v.name == "deformable")
            .ok_or("scenes/renewing.toml has no variant `deformable`")?
            .clone();
        v.params.dt = dt;
        v.method = method;
        return build_model(&scene, &v, scene.seed).map_err(|e| e.to_string());
    }
    let (beta, alpha, bending_delta) = *LAW.get_or_init(|| (4.0, 1.01, 0.0));
    let p = Params {
        dt,
        beta,
        alpha,
        bending_delta,
        ..Params::default()
    };
    let size = LatticeSize {
        nx: 8,
        ny: 10,
        nz: 2,
        ng: 1,
    };
    let t = new_lattice(size, [0.25; 3], p, 1).map_err(|e| e.to_string())?;
    let mut m = Model::new(t).map_err(|e| e.to_string())?;
    m.set_method(method).map_err(|e| e.to_string())?;
    Ok(m)
}

/// Runs to `duration`; returns the end state and the stepping wall time (s).
fn run(dt: f64, method: Method, duration: f64) -> Result<(End, f64), String> {
    let mut m = model(dt, method)?;
    let steps = (duration / dt).round() as u64;
    let t0 = Instant::now();
    m.step(steps)
        .map_err(|e| format!("{} dt {dt}: {e}", method.name()))?;
    let wall = t0.elapsed().as_secs_f64();
    let s = sample(&mut m).map_err(|e| e.to_string())?;
    let bx = m.tissue().periodic_box();
    Ok((
        End {
            pos: m.tissue().positions().to_vec(),
            cells: m.tissue().kinds().iter().map(|k| k.is_cell()).collect(),
            ids: m.tissue().ids().to_vec(),
            events: m.events(),
            mean_abs_g: s.mean_abs_g,
            lx: bx.lx,
            ly: bx.ly,
            force_evals: m.force_evaluations(),
        },
        wall,
    ))
}

/// The fastest of repeated runs (at least `min_reps`, until `budget` s of stepping).
fn timed(dt: f64, method: Method, duration: f64, budget: f64) -> Result<(End, f64), String> {
    let (end, mut best) = run(dt, method, duration)?;
    let (mut total, mut reps) = (best, 1);
    while total < budget && reps < 5 {
        let (_, w) = run(dt, method, duration)?;
        best = best.min(w);
        total += w;
        reps += 1;
    }
    Ok((end, best))
}

/// (max, RMS) of the minimum-image distance between the cells of `a` and those of `b` with the same
/// id, and how many cells of either have no namesake in the other (a run whose events differed: another
/// cell divided or died).
fn position_error(a: &End, b: &End) -> (f64, f64, usize) {
    let in_b: std::collections::HashMap<u64, usize> = (0..b.pos.len())
        .filter(|&j| b.cells[j])
        .map(|j| (b.ids[j], j))
        .collect();
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    let mut unmatched = 0;
    for i in 0..a.pos.len() {
        if !a.cells[i] {
            continue;
        }
        let Some(&j) = in_b.get(&a.ids[i]) else {
            unmatched += 1;
            continue;
        };
        let (p, q) = (a.pos[i], b.pos[j]);
        let mut d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        d[0] -= a.lx * (d[0] / a.lx).round();
        d[1] -= a.ly * (d[1] / a.ly).round();
        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        max = max.max(r2.sqrt());
        sum += r2;
        n += 1;
    }
    unmatched += in_b.len() - n;
    (max, (sum / n.max(1) as f64).sqrt(), unmatched)
}

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("epi-workprec: {e}");
            ExitCode::FAILURE
        }
    }
}

fn real_main() -> Result<(), String> {
    let mut quick = false;
    let mut fine = false;
    let mut renewing = false;
    let mut reference_run = (Method::Rk4, DT_PAPER / 64.0);
    let mut law = (4.0, 1.01, 0.0);
    let mut duration = None;
    let mut out = PathBuf::from("out/workprec");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--quick" => quick = true,
            "--fine" => fine = true,
            "--scene" => match args.next().as_deref() {
                Some("relaxation") => renewing = false,
                Some("renewing") => renewing = true,
                other => {
                    return Err(format!(
                        "--scene {}: expected `relaxation` or `renewing`\n{USAGE}",
                        other.unwrap_or("(nothing)")
                    ))
                }
            },
            "--reference" => {
                let v = args
                    .next()
                    .ok_or(format!("--reference needs METHOD:DT\n{USAGE}"))?;
                let (name, dt) = v
                    .split_once(':')
                    .ok_or(format!("--reference `{v}`: expected METHOD:DT\n{USAGE}"))?;
                let dt: f64 = dt
                    .parse()
                    .map_err(|_| format!("--reference `{v}`: `{dt}` is not a number\n{USAGE}"))?;
                if !(dt.is_finite() && dt > 0.0) {
                    return Err(format!("--reference `{v}`: dt must be > 0\n{USAGE}"));
                }
                let method = Method::parse(name, 0.0).map_err(|e| {
                    format!("--reference `{v}`: {e} (a fixed-step method: euler, heun, rk4)")
                })?;
                reference_run = (method, dt);
            }
            "--duration" => {
                let v: f64 = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or(format!("--duration needs a number of hours\n{USAGE}"))?;
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!("--duration {v} must be > 0\n{USAGE}"));
                }
                duration = Some(v);
            }
            "--beta" | "--alpha" | "--delta" => {
                let v: f64 = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .ok_or(format!("{a} needs a number\n{USAGE}"))?;
                match a.as_str() {
                    "--beta" => law.0 = v,
                    "--alpha" => law.1 = v,
                    _ => law.2 = v,
                }
            }
            "--out" => {
                out = PathBuf::from(
                    args.next()
                        .ok_or(format!("--out needs a folder\n{USAGE}"))?,
                )
            }
            other => return Err(format!("unknown argument `{other}`\n{USAGE}")),
        }
    }
    LAW.set(law)
        .map_err(|_| "parameters set twice".to_string())?;
    RENEWING
        .set(renewing)
        .map_err(|_| "scene set twice".to_string())?;
    if renewing && law != (4.0, 1.01, 0.0) {
        return Err(format!(
            "--beta, --alpha and --delta apply to the relaxation scene only\n{USAGE}"
        ));
    }
    let duration = duration.unwrap_or(match (quick, renewing) {
        (true, _) => 0.1,
        (false, false) => 0.5,
        (false, true) => 1.0,
    });
    let budget = if quick { 0.0 } else { 0.3 };
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    if renewing {
        println!(
            "epi-workprec: scenes/renewing.toml, variant deformable ([8,10,2,1], turnover with renewal \
             and anoikis, cells' triangulation), seed 1, {duration} h; cells matched by id; {cores} \
             core(s) available, one thread used"
        );
    } else {
        println!(
            "epi-workprec: relaxation [8,10,2,1], perturbation 0.25, no turnover, seed 1, {duration} h, \
             beta = {}, alpha = {}, bending_delta = {}; {cores} core(s) available, one thread used",
            law.0, law.1, law.2
        );
    }
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let t0 = Instant::now();
    let (ref_method, ref_dt) = reference_run;
    let ref_name = ref_method.name();
    let (reference, ref_wall) = run(ref_dt, ref_method, duration)?;
    // The reference's own error, estimated against the same method at twice its step (every method
    // is first order on this model, so this is the size of the reference's own error).
    let (coarser, _) = run(2.0 * ref_dt, ref_method, duration)?;
    let (ref_max, ref_rms, ref_lost) = position_error(&coarser, &reference);
    let ref_g = (coarser.mean_abs_g - reference.mean_abs_g).abs();
    println!(
        "reference: {ref_name} at dt = {ref_dt:.4e} h ({} force evaluations, {ref_wall:.1} s), mean |G| = {:.6e}",
        reference.force_evals, reference.mean_abs_g
    );
    if renewing {
        let e = &reference.events;
        println!(
            "reference's events: {} divisions, {} apoptosis onsets, {} apoptotic and {} anoikis removals; \
             at twice its step {} cells differ",
            e.divisions, e.apoptosis_onsets, e.apoptotic_removals, e.anoikis_removals, ref_lost
        );
    }
    println!(
        "reference's own error, |{ref_name}(dt_ref) - {ref_name}(2 dt_ref)|: max {ref_max:.2e} CD, RMS {ref_rms:.2e} CD, \
         mean |G| {ref_g:.2e} (errors below these are not resolved)"
    );

    let fixed = |v: &[f64]| v.to_vec();
    let plans: Vec<(&'static str, Vec<f64>)> = if quick {
        vec![
            ("euler", fixed(&[0.002, 0.001, 0.0005])),
            ("heun", fixed(&[0.004, 0.002, 0.001])),
            ("rk4", fixed(&[0.01, 0.005, 0.0025])),
            ("bs32", fixed(&[1e-4, 1e-6])),
            ("capped_euler", fixed(&[1e-3, 1e-4])),
        ]
    } else {
        vec![
            (
                "euler",
                fixed(&[0.004, 0.002, 0.001, 0.0005, 0.00025, 0.000125]),
            ),
            ("heun", fixed(&[0.01, 0.005, 0.0025, 0.00125, 0.000625])),
            ("rk4", fixed(&[0.01, 0.005, 0.0025, 0.00125, 0.000625])),
            ("bs32", fixed(&[1e-2, 1e-3, 1e-4, 3e-5, 1e-5])),
            ("capped_euler", fixed(&[3e-3, 1e-3, 3e-4, 1e-4])),
        ]
    };
    // `--fine`: halvings of the fixed steps down to 0.001/1024 (Euler, Heun; Euler to 0.001/2048 on the
    // renewing scene; RK4, four evaluations a step for the same first order, to 0.001/256) and tighter
    // tolerances, for the 1e-5 targets.
    let plans: Vec<(&'static str, Vec<f64>)> = if fine {
        let halvings = |from: f64, to_div: f64| {
            let mut v = Vec::new();
            let mut dt = from / 2.0;
            while dt >= DT_PAPER / to_div * (1.0 - 1e-9) {
                v.push(dt);
                dt /= 2.0;
            }
            v
        };
        plans
            .into_iter()
            .map(|(name, mut knobs)| {
                let last = *knobs.last().expect("every plan has runs");
                knobs.extend(match name {
                    // With events, Euler one halving further: the max error's 1e-5.
                    "euler" if renewing => halvings(last, 2048.0),
                    "euler" | "heun" => halvings(last, 1024.0),
                    "rk4" => halvings(last, 256.0),
                    "bs32" => vec![3e-6, 1e-6],
                    _ => vec![3e-5, 1e-5, 3e-6, 1e-6],
                });
                (name, knobs)
            })
            .collect()
    } else {
        plans
    };
    let mut runs = Vec::new();
    for (name, knobs) in &plans {
        for &knob in knobs {
            let (dt, method) = match *name {
                "euler" | "heun" | "rk4" => (knob, Method::parse(name, 0.0)),
                // With turnover, events on the paper's grid (divisions and deaths happen only
                // between event steps: a coarser grid would move them).
                _ if renewing => (DT_PAPER, Method::parse(name, knob)),
                _ => (DT_EVENTS_ADAPTIVE, Method::parse(name, knob)),
            };
            let method = method.map_err(|e| e.to_string())?;
            let r = match timed(dt, method, duration, budget) {
                Ok(r) => r,
                Err(e) => {
                    println!("  {name:<12} {knob:>10.3e}: refused ({e})");
                    continue;
                }
            };
            let (end, wall) = r;
            let (max_err, rms_err, lost) = position_error(&end, &reference);
            runs.push(Run {
                method: name,
                knob,
                dt,
                force_evals: end.force_evals,
                wall,
                max_err,
                rms_err,
                g_err: (end.mean_abs_g - reference.mean_abs_g).abs(),
                lost,
            });
        }
    }

    let mut csv = String::from(
        "method,knob,dt,force_evaluations,wall_s,max_err,rms_err,mean_abs_G_err,cells_unmatched\n",
    );
    println!(
        "\n{:<13} {:>10} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10} {:>9}",
        "method",
        "dt|tol",
        "event dt",
        "f-evals",
        "wall (s)",
        "max err",
        "RMS err",
        "|G| err",
        "unmatched"
    );
    for r in &runs {
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{},{:e},{:e},{:e},{:e},{}",
            r.method, r.knob, r.dt, r.force_evals, r.wall, r.max_err, r.rms_err, r.g_err, r.lost
        );
        println!(
            "{:<13} {:>10.3e} {:>9.1e} {:>9} {:>10.4} {:>10.3e} {:>10.3e} {:>10.3e} {:>9}",
            r.method, r.knob, r.dt, r.force_evals, r.wall, r.max_err, r.rms_err, r.g_err, r.lost
        );
    }
    write_atomic(&out.join("workprec.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;

    println!(
        "\nobserved order of the fixed-step methods: successive dt pairs (max position error), and the \
         least-squares slope of log(error) on log(dt) over dt <= 2.5e-3 (max, RMS, mean |G|):"
    );
    for name in ["euler", "heun", "rk4"] {
        let rs: Vec<&Run> = runs.iter().filter(|r| r.method == name).collect();
        let pairs: Vec<String> = rs
            .windows(2)
            .map(|w| {
                let p = (w[0].max_err / w[1].max_err).ln() / (w[0].dt / w[1].dt).ln();
                format!("{p:.2}")
            })
            .collect();
        let fine: Vec<&&Run> = rs
            .iter()
            .filter(|r| r.dt <= 2.5e-3 * (1.0 + 1e-9))
            .collect();
        let slope = |f: fn(&Run) -> f64| {
            let pts: Vec<(f64, f64)> = fine.iter().map(|r| (r.dt.ln(), f(r).ln())).collect();
            let n = pts.len() as f64;
            let (mx, my) = (
                pts.iter().map(|p| p.0).sum::<f64>() / n,
                pts.iter().map(|p| p.1).sum::<f64>() / n,
            );
            let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
            sxy / sxx
        };
        println!(
            "  {name:<6} pairs {}; fitted {:.2} (max), {:.2} (RMS), {:.2} (mean |G|) over {} runs",
            pairs.join(", "),
            slope(|r| r.max_err),
            slope(|r| r.rms_err),
            slope(|r| r.g_err),
            fine.len()
        );
    }

    let euler_paper = runs
        .iter()
        .find(|r| r.method == "euler" && r.knob == DT_PAPER);
    if let Some(e) = euler_paper {
        println!(
            "\nforward Euler at dt = 0.001: {:.4} s, max error {:.2e} CD, RMS {:.2e} CD, |G| error {:.2e}",
            e.wall, e.max_err, e.rms_err, e.g_err
        );
    }
    println!(
        "\nfastest run reaching each accuracy, with every finer run of its method (time ratio against \
         forward Euler at dt = 0.001):\n"
    );
    println!("| error measure | target | fastest run | wall (s) | its error | Euler dt=0.001 / fastest | fastest Euler run |");
    println!("|---|---|---|---|---|---|---|");
    type Metric = fn(&Run) -> f64;
    // A run whose events differed from the reference's (a cell without namesake) reaches no position
    // target: its cells are not the reference's.
    let metrics: [(&str, Metric, f64); 3] = [
        (
            "max position (CD)",
            |r| if r.lost > 0 { f64::INFINITY } else { r.max_err },
            ref_max,
        ),
        (
            "RMS position (CD)",
            |r| if r.lost > 0 { f64::INFINITY } else { r.rms_err },
            ref_rms,
        ),
        ("mean abs G", |r| r.g_err, ref_g),
    ];
    for (what, metric, floor) in metrics {
        for target in [1e-3, 1e-5] {
            if target < floor {
                println!(
                    "| {what} | {target:.0e} | not measurable: the reference's own error is {floor:.1e} | | | | |"
                );
                continue;
            }
            // A run reaches the target when it and every finer run of its method do (errors of this
            // non-smooth model are not monotone in dt: a lucky coarse run does not count).
            let reaches = |r: &Run| {
                runs.iter()
                    .filter(|q| q.method == r.method && q.knob <= r.knob)
                    .all(|q| metric(q) <= target)
            };
            let fastest = |euler_only: bool| {
                runs.iter()
                    .filter(|r| reaches(r) && (!euler_only || r.method == "euler"))
                    .min_by(|a, b| a.wall.total_cmp(&b.wall))
            };
            match fastest(false) {
                Some(b) => {
                    let ratio = euler_paper
                        .map(|e| format!("{:.2}", e.wall / b.wall))
                        .unwrap_or_else(|| "-".into());
                    let fe = fastest(true)
                        .map(|e| format!("dt {:.2e}, {:.3} s", e.knob, e.wall))
                        .unwrap_or_else(|| "none reaches it".into());
                    println!(
                        "| {what} | {target:.0e} | {} {:.2e} | {:.3} | {:.2e} | {ratio} | {fe} |",
                        b.method,
                        b.knob,
                        b.wall,
                        metric(b)
                    );
                }
                None => println!("| {what} | {target:.0e} | no run reaches it | | | | |"),
            }
        }
    }

    let mut plot = LinePlot::new(
        &format!(
            "Work-precision, {} {duration} h",
            if renewing {
                "renewing (deformable)"
            } else {
                "relaxation"
            }
        ),
        "wall time (s)",
        "max position error (CD)",
    )
    .x_scale(Scale::Log10)
    .y_scale(Scale::Log10);
    for (name, _) in &plans {
        let rs: Vec<&Run> = runs
            .iter()
            .filter(|r| r.method == *name && r.max_err > 0.0 && r.wall > 0.0)
            .collect();
        if rs.is_empty() {
            continue;
        }
        plot = plot.series(Series::new(
            name,
            rs.iter().map(|r| r.wall).collect(),
            rs.iter().map(|r| r.max_err).collect(),
        ));
    }
    let (w0, w1) = runs.iter().fold((f64::MAX, 0.0f64), |(a, b), r| {
        (a.min(r.wall), b.max(r.wall))
    });
    if ref_max > 0.0 && w1 > w0 {
        plot = plot.series(Series::new(
            "reference's own error",
            vec![w0, w1],
            vec![ref_max, ref_max],
        ));
    }
    plot.save_png(out.join("workprec.png"), 900, 650)
        .map_err(|e| e.to_string())?;
    println!(
        "\nwrote {}/workprec.csv and workprec.png in {:.0} s",
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
