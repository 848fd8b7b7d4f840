//! The command-line program. At this stage: build a lattice tissue and write it as VTK.
//!
//! ```text
//! epithelium lattice --size NX,NY,NZ,NG [--perturb A] [--seed S] --out FILE.vtu
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use epithelium::io::vtk::{write_vtu, PointData};
use epithelium::{new_lattice, LatticeSize, Params};

const USAGE: &str =
    "usage: epithelium lattice --size NX,NY,NZ,NG [--perturb A] [--seed S] --out FILE.vtu";

fn parse_args(args: &[String]) -> Result<(LatticeSize, f64, u64, PathBuf), String> {
    let mut size = None;
    let mut perturb = 0.0;
    let mut seed = 1u64;
    let mut out = None;
    let mut it = args.iter();
    match it.next().map(String::as_str) {
        Some("lattice") => {}
        Some(other) => return Err(format!("unknown command `{other}`\n{USAGE}")),
        None => return Err(USAGE.into()),
    }
    while let Some(flag) = it.next() {
        let mut value = || {
            it.next()
                .ok_or_else(|| format!("`{flag}` needs a value\n{USAGE}"))
        };
        match flag.as_str() {
            "--size" => {
                let v = value()?;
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
                size = Some(LatticeSize {
                    nx: parts[0],
                    ny: parts[1],
                    nz: parts[2],
                    ng: parts[3],
                });
            }
            "--perturb" => {
                let v = value()?;
                perturb = v
                    .parse()
                    .map_err(|_| format!("`--perturb` = `{v}` is not a number"))?;
            }
            "--seed" => {
                let v = value()?;
                seed = v
                    .parse()
                    .map_err(|_| format!("`--seed` = `{v}` is not a non-negative integer"))?;
            }
            "--out" => out = Some(PathBuf::from(value()?)),
            other => return Err(format!("unknown option `{other}`\n{USAGE}")),
        }
    }
    let size = size.ok_or_else(|| format!("`--size` is required\n{USAGE}"))?;
    let out = out.ok_or_else(|| format!("`--out` is required\n{USAGE}"))?;
    Ok((size, perturb, seed, out))
}

fn run(args: &[String]) -> Result<String, String> {
    let (size, perturb, seed, out) = parse_args(args)?;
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

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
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
