//! Diagnostic: a fixed starting state for measuring steps. `save` runs one variant of a scene for HOURS
//! and writes the model's checkpoint to FILE; `run` restores FILE and takes STEPS steps, printing the
//! wall time per step, the model's own split, and a hash of the positions at the end (equal hashes: the
//! same trajectory bit for bit). The same run under `valgrind --tool=callgrind` counts instructions,
//! which repeat exactly, where this host's wall times vary by 10-20% (BENCHMARKS.md, "Session 17").
//!
//!     cargo run --release --example steps_from -- save scenes/migration.toml fixed 12 /tmp/m12.ckpt
//!     cargo run --release --example steps_from -- run /tmp/m12.ckpt 3000
use epithelium::model::Model;
use epithelium::scene::file::Scene;
use epithelium::scene::run::build_model;
use std::process::ExitCode;
use std::time::Instant;

fn main() -> ExitCode {
    let a: Vec<String> = std::env::args().collect();
    let r = match a.get(1).map(String::as_str) {
        Some("save") if a.len() == 6 => save(&a[2], &a[3], &a[4], &a[5]),
        Some("run") if a.len() == 4 => run(&a[2], &a[3]),
        _ => Err("usage: steps_from save SCENE VARIANT HOURS FILE | run FILE STEPS".to_string()),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("steps_from: {e}");
            ExitCode::FAILURE
        }
    }
}

fn save(path: &str, variant: &str, hours: &str, file: &str) -> Result<(), String> {
    let scene = Scene::load(std::path::Path::new(path)).map_err(|e| e.to_string())?;
    let v = scene
        .variant(variant)
        .ok_or_else(|| format!("{path} has no variant `{variant}`"))?;
    let hours: f64 = hours
        .parse()
        .map_err(|_| format!("HOURS `{hours}` is not a number"))?;
    if hours.is_nan() || hours < 0.0 {
        return Err(format!("HOURS must be at least 0, got {hours}"));
    }
    let mut m = build_model(&scene, v, scene.seed).map_err(|e| e.to_string())?;
    m.step((hours / v.params.dt).round() as u64)
        .map_err(|e| e.to_string())?;
    std::fs::write(file, m.checkpoint(Vec::new())).map_err(|e| format!("{file}: {e}"))
}

fn run(file: &str, steps: &str) -> Result<(), String> {
    let steps: u64 = steps
        .parse()
        .map_err(|_| format!("STEPS `{steps}` is not a whole number"))?;
    if steps == 0 {
        return Err("STEPS must be at least 1".to_string());
    }
    let bytes = std::fs::read(file).map_err(|e| format!("{file}: {e}"))?;
    let (mut m, _) = Model::restore(&bytes).map_err(|e| format!("{file}: {e}"))?;
    let s0 = m.step_times();
    let t0 = Instant::now();
    m.step(steps).map_err(|e| e.to_string())?;
    let wall = t0.elapsed().as_secs_f64();
    let s = m.step_times();
    let us = |x: f64| x / steps as f64 * 1e6;
    let hash = m
        .tissue()
        .positions()
        .iter()
        .flatten()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, x| {
            (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3)
        });
    println!(
        "{steps} steps from {file}: {:.1} us/step (connectivity {:.1}, forces {:.1}, events {:.1}); \
         {} nodes at the end; positions hash {hash:016x}; {} cores available",
        us(wall),
        us(s.connectivity - s0.connectivity),
        us(s.forces - s0.forces),
        us(s.events - s0.events),
        m.len(),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    Ok(())
}
