//! Diagnostic: runs one variant of a scene (one realisation, its seed) in blocks of equal length and
//! prints, per block, the wall time per step and the model's own split (connectivity, forces, events),
//! the node count at the end of the block, and what the connectivity's checks did over the block: exact
//! tests per check against the predicates there are, whole and partial renewals of the certificate,
//! checks that looked at nothing (`untouched`) or only at the moved nodes' tetrahedra (`local`), moves
//! made in halves, repairs and rebuilds. It shows where a scene's time goes, and when (BENCHMARKS.md,
//! "Session 11-12": the relaxation by the hundred steps, the fixed migration by 20 h).
//! Run: cargo run --release --example scene_blocks -- scenes/relaxation.toml relaxation 2 0.1
//!      cargo run --release --example scene_blocks -- scenes/migration.toml fixed 480 20
use epithelium::scene::file::Scene;
use epithelium::scene::run::build_model;
use std::process::ExitCode;
use std::time::Instant;

fn main() -> ExitCode {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 5 {
        eprintln!("usage: scene_blocks SCENE VARIANT HOURS BLOCK_HOURS");
        return ExitCode::from(2);
    }
    match run(&a[1], &a[2], &a[3], &a[4]) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("scene_blocks: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(path: &str, variant: &str, hours: &str, block: &str) -> Result<(), String> {
    let hours: f64 = hours
        .parse()
        .map_err(|_| format!("HOURS `{hours}` is not a number"))?;
    let block: f64 = block
        .parse()
        .map_err(|_| format!("BLOCK_HOURS `{block}` is not a number"))?;
    if !(hours > 0.0 && block > 0.0 && block <= hours) {
        return Err(format!(
            "need 0 < BLOCK_HOURS <= HOURS, got {block} and {hours}"
        ));
    }
    let scene = Scene::load(std::path::Path::new(path)).map_err(|e| e.to_string())?;
    let v = scene
        .variant(variant)
        .ok_or_else(|| format!("{path} has no variant `{variant}`"))?;
    let mut m = build_model(&scene, v, scene.seed).map_err(|e| e.to_string())?;
    let per = (block / v.params.dt).round().max(1.0) as u64;
    let blocks = (hours / block).round() as u64;
    println!(
        "scene_blocks: {path} variant `{variant}`, {blocks} blocks of {per} steps, {} cores available",
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let (mut c0, mut s0, mut e0) = (m.connectivity().check_stats(), m.step_times(), m.events());
    for b in 0..blocks {
        let t0 = Instant::now();
        m.step(per).map_err(|e| format!("block {b}: {e}"))?;
        let wall = t0.elapsed().as_secs_f64();
        let (c, s, e) = (m.connectivity().check_stats(), m.step_times(), m.events());
        let us = |x: f64| x / per as f64 * 1e6;
        let checks = (c.checks - c0.checks).max(1) as f64;
        println!(
            "{:7.2}-{:7.2} h: {:7.1} us/step (connectivity {:7.1}, forces {:6.1}, events {:6.1}); \
             {} nodes; tested per check {:6.0} of {:6.0}; renewals {} partial {}; untouched {} \
             local {}; halved {}; repairs {} rebuilds {}",
            b as f64 * block,
            (b + 1) as f64 * block,
            us(wall),
            us(s.connectivity - s0.connectivity),
            us(s.forces - s0.forces),
            us(s.events - s0.events),
            m.len(),
            (c.tested - c0.tested) as f64 / checks,
            (c.total - c0.total) as f64 / checks,
            c.renewals - c0.renewals,
            c.partial_renewals - c0.partial_renewals,
            c.untouched - c0.untouched,
            c.local - c0.local,
            c.halved - c0.halved,
            e.repairs - e0.repairs,
            e.rebuilds - e0.rebuilds
        );
        (c0, s0, e0) = (c, s, e);
    }
    Ok(())
}
