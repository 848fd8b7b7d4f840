//! The command-line program.
//!
//! ```text
//! epithelium run SCENE.toml --out DIR [--realisations N] [--seed S] [--duration H] [--threads T] [--no-frames]
//!                [--checkpoint-every H] [--resume] [--variant NAME]...
//! epithelium lattice --size NX,NY,NZ,NG [--perturb A] [--seed S] --out FILE.vtu
//! epithelium calibrate --out DIR
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use epithelium::io::vtk::{write_vtu, PointData};
use epithelium::scene::calibration::write_calibration;
use epithelium::scene::file::Scene;
use epithelium::scene::run::{run_scene, RunConfig};
use epithelium::{new_lattice, LatticeSize, Params};

const USAGE: &str = "usage:
  epithelium run SCENE.toml --out DIR [--realisations N] [--seed S] [--duration H] [--threads T] [--no-frames]
                 [--checkpoint-every H] [--resume] [--variant NAME]...   (--variant: run only these variants)
  epithelium lattice --size NX,NY,NZ,NG [--perturb A] [--seed S] --out FILE.vtu
  epithelium calibrate --out DIR";

/// Flags of a command: `--name value` pairs and bare switches.
struct Flags {
    pairs: Vec<(String, String)>,
    switches: Vec<String>,
    positional: Vec<String>,
}

fn parse_flags(args: &[String], switches: &[&str]) -> Result<Flags, String> {
    let mut f = Flags {
        pairs: Vec::new(),
        switches: Vec::new(),
        positional: Vec::new(),
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if switches.contains(&a.as_str()) {
            f.switches.push(a.clone());
        } else if a.starts_with("--") {
            let v = it
                .next()
                .ok_or_else(|| format!("`{a}` needs a value\n{USAGE}"))?;
            f.pairs.push((a.clone(), v.clone()));
        } else {
            f.positional.push(a.clone());
        }
    }
    Ok(f)
}

impl Flags {
    fn get(&self, name: &str) -> Option<&str> {
        self.pairs
            .iter()
            .rev()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
    fn parse<T: std::str::FromStr>(&self, name: &str, what: &str) -> Result<Option<T>, String> {
        self.get(name)
            .map(|v| {
                v.parse::<T>()
                    .map_err(|_| format!("`{name}` = `{v}` is not {what}"))
            })
            .transpose()
    }
    fn check_known(&self, known: &[&str]) -> Result<(), String> {
        match self
            .pairs
            .iter()
            .find(|(k, _)| !known.contains(&k.as_str()))
        {
            Some((k, _)) => Err(format!("unknown option `{k}`\n{USAGE}")),
            None => Ok(()),
        }
    }
}

fn cmd_lattice(args: &[String]) -> Result<String, String> {
    let f = parse_flags(args, &[])?;
    f.check_known(&["--size", "--perturb", "--seed", "--out"])?;
    let v = f
        .get("--size")
        .ok_or_else(|| format!("`--size` is required\n{USAGE}"))?;
    let parts: Vec<u32> = v
        .split(',')
        .map(|s| s.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            format!("`--size` = `{v}`: expected four non-negative integers NX,NY,NZ,NG")
        })?;
    if parts.len() != 4 {
        return Err(format!(
            "`--size` = `{v}`: expected four integers NX,NY,NZ,NG"
        ));
    }
    let size = LatticeSize {
        nx: parts[0],
        ny: parts[1],
        nz: parts[2],
        ng: parts[3],
    };
    let perturb: f64 = f.parse("--perturb", "a number")?.unwrap_or(0.0);
    let seed: u64 = f.parse("--seed", "a non-negative integer")?.unwrap_or(1);
    let out = PathBuf::from(
        f.get("--out")
            .ok_or_else(|| format!("`--out` is required\n{USAGE}"))?,
    );
    let t = new_lattice(size, [perturb; 3], Params::default(), seed).map_err(|e| e.to_string())?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create `{}`: {e}", dir.display()))?;
    }
    let kinds: Vec<i64> = t.kinds().iter().map(|&k| k as i64).collect();
    let ids: Vec<i64> = t.ids().iter().map(|&i| i as i64).collect();
    write_vtu(
        &out,
        t.positions(),
        &[PointData::Int("kind", &kinds), PointData::Int("id", &ids)],
        &[],
    )
    .map_err(|e| e.to_string())?;
    let [g, s, e] = t.count_by_kind();
    Ok(format!(
        "wrote {} ({} nodes: {e} epithelial, {s} stromal, {g} ghost; box {} x {:.6})",
        out.display(),
        t.len(),
        t.periodic_box().lx,
        t.periodic_box().ly
    ))
}

fn cmd_run(args: &[String]) -> Result<String, String> {
    let f = parse_flags(args, &["--no-frames", "--resume"])?;
    f.check_known(&[
        "--out",
        "--realisations",
        "--seed",
        "--duration",
        "--threads",
        "--checkpoint-every",
        "--variant",
    ])?;
    let [scene_path] = f.positional.as_slice() else {
        return Err(format!("`run` takes one scene file\n{USAGE}"));
    };
    let mut scene = Scene::load(std::path::Path::new(scene_path)).map_err(|e| e.to_string())?;
    // `--variant NAME` (repeatable): only the named variants run, in the scene's order.
    let wanted: Vec<&str> = f
        .pairs
        .iter()
        .filter(|(k, _)| k == "--variant")
        .map(|(_, v)| v.as_str())
        .collect();
    if !wanted.is_empty() {
        let names: Vec<&str> = scene.variants.iter().map(|v| v.name.as_str()).collect();
        if let Some(w) = wanted.iter().find(|w| !names.contains(w)) {
            return Err(format!(
                "`--variant` = `{w}`: scene `{}` ({scene_path}) has the variants {names:?}",
                scene.name
            ));
        }
        scene.variants.retain(|v| wanted.contains(&v.name.as_str()));
    }
    let out = PathBuf::from(
        f.get("--out")
            .ok_or_else(|| format!("`--out` is required\n{USAGE}"))?,
    );
    let threads = f
        .parse::<usize>("--threads", "a positive integer")?
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let cfg = RunConfig {
        out: out.clone(),
        realisations: f.parse("--realisations", "a positive integer")?,
        seed: f.parse("--seed", "a non-negative integer")?,
        duration: f.parse("--duration", "a number of hours")?,
        frames: !f.switches.iter().any(|s| s == "--no-frames"),
        progress: true,
        threads,
        checkpoint_every: f.parse("--checkpoint-every", "a number of hours")?,
        resume: f.switches.iter().any(|s| s == "--resume"),
    };
    if let Some(h) = cfg.checkpoint_every {
        if !(h.is_finite() && h > 0.0) {
            return Err(format!(
                "`--checkpoint-every` = {h} must be a positive number of hours"
            ));
        }
    }
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create `{}`: {e}", out.display()))?;
    let start = std::time::Instant::now();
    eprintln!(
        "epithelium: running scene `{}` ({}) into {}",
        scene.name,
        scene_path,
        out.display()
    );
    let res = run_scene(&scene, &cfg).map_err(|e| e.to_string())?;
    let mut msg = format!(
        "ran {} realisations of `{}` in {:.1} s; wrote {}/curvature.png, summary.csv and per-realisation CSV",
        res.realisations.len(),
        scene.name,
        start.elapsed().as_secs_f64(),
        out.display()
    );
    for v in &scene.variants {
        let rs = res.of(&v.name);
        let first: f64 = rs.iter().map(|r| r.samples[0].mean_abs_g).sum::<f64>() / rs.len() as f64;
        let last: f64 = rs
            .iter()
            .map(|r| r.samples.last().map_or(f64::NAN, |s| s.mean_abs_g))
            .sum::<f64>()
            / rs.len() as f64;
        msg.push_str(&format!(
            "\n  {}: mean |G| {first:.4e} at t = 0, {last:.4e} at the end",
            v.name
        ));
    }
    if scene.migration.is_some() {
        let rep =
            epithelium::scene::migration_report::summarise(&res).map_err(|e| e.to_string())?;
        msg.push_str(&format!(
            "\n  migration (from {} h; written: migration_*.csv, z_by_x.csv, migration_ks.txt, \
             z_distribution.png, migration_times.png, migration_speed.png):",
            scene.migration.map_or(0.0, |c| c.from)
        ));
        for v in &rep.variants {
            msg.push_str(&format!(
                "\n  {}: {} transits, median migration time {:.2} h; epithelial z range {:.3} CD \
                 (central 98%), {:.3} CD (all), median z across x varies by {:.3} CD",
                v.name,
                v.times.len(),
                v.median_time,
                v.z_range_98,
                v.z_range_full,
                v.z_profile_range
            ));
        }
        if let Some((d, p)) = rep.ks {
            msg.push_str(&format!(
                "\n  two-sample KS of the migration times ({} against {}): D = {d:.4}, p = {p:.4}",
                rep.variants[0].name, rep.variants[1].name
            ));
        }
    }
    Ok(msg)
}

/// The supplement's calibration figure: `calibration.csv`, `calibration.png` and the zero-contour heights.
fn cmd_calibrate(args: &[String]) -> Result<String, String> {
    let f = parse_flags(args, &[])?;
    f.check_known(&["--out"])?;
    if let Some(p) = f.positional.first() {
        return Err(format!(
            "`calibrate` takes no positional argument (got `{p}`)\n{USAGE}"
        ));
    }
    let out = PathBuf::from(
        f.get("--out")
            .ok_or_else(|| format!("`--out` is required\n{USAGE}"))?,
    );
    let s = write_calibration(&out).map_err(|e| e.to_string())?;
    let show = |z: Option<f64>| z.map_or("none (springs win)".to_string(), |z| format!("{z:.4}"));
    let mut msg = format!(
        "wrote {0}/calibration.csv and {0}/calibration.png\nzero contour of |F_int| - |F_bend| (dz*):",
        out.display()
    );
    for h in &s.heights {
        msg.push_str(&format!(
            "\n  alpha {:<4} rho {}: C = 0.7: {:<8} C = 0.9: {}",
            h.alpha,
            h.rho,
            show(h.at_07),
            show(h.at_09)
        ));
    }
    Ok(msg)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("run") => cmd_run(&args[1..]),
        Some("lattice") => cmd_lattice(&args[1..]),
        Some("calibrate") => cmd_calibrate(&args[1..]),
        Some("--help") | Some("-h") | None => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Some(other) => Err(format!("unknown command `{other}`\n{USAGE}")),
    };
    match result {
        Ok(msg) => {
            println!("{msg}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("epithelium: {e}");
            ExitCode::from(2)
        }
    }
}
