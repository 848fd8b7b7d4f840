//! Runs a scene with the connectivity's self-audit on (`Model::set_connectivity_audit`): every
//! certificate selection compared with testing every predicate, the triangulation validated after
//! every refresh and its adjacency after every division and death, for both triangulations. Exits
//! with status 1 on any finding, printing the first ones.
//!
//! `cargo run --release --example audit_scene -- [SCENE] [VARIANT] [HOURS] [SEED]`
//! (default: scenes/renewing.toml, deformable, 6 h, seed 1).
use epithelium::scene::file::Scene;
use epithelium::scene::run::build_model;
use std::process::ExitCode;

fn main() -> ExitCode {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let path = a.first().map_or("scenes/renewing.toml", |s| s.as_str());
    let variant = a.get(1).map_or("deformable", |s| s.as_str());
    let hours: f64 = match a.get(2).map_or(Ok(6.0), |s| s.parse()) {
        Ok(h) if h > 0.0 => h,
        _ => {
            eprintln!(
                "audit_scene: HOURS must be a positive number, got {:?}",
                a.get(2)
            );
            return ExitCode::from(2);
        }
    };
    let seed: u64 = match a.get(3).map_or(Ok(1), |s| s.parse()) {
        Ok(s) => s,
        Err(_) => {
            eprintln!(
                "audit_scene: SEED must be a non-negative integer, got {:?}",
                a.get(3)
            );
            return ExitCode::from(2);
        }
    };
    let run = || -> Result<(u64, epithelium::connectivity::Audit, String), String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
        let scene = Scene::parse(&text, path).map_err(|e| e.to_string())?;
        let v = scene
            .variant(variant)
            .ok_or(format!("{path} has no variant `{variant}`"))?;
        let mut m = build_model(&scene, v, seed).map_err(|e| e.to_string())?;
        m.set_connectivity_audit(true);
        let steps = (hours / v.params.dt).round() as u64;
        m.step(steps).map_err(|e| e.to_string())?;
        let audit = m.connectivity_audit().ok_or("the audit went off")?;
        Ok((steps, audit, format!("{:?}", m.events())))
    };
    match run() {
        Ok((steps, a, events)) => {
            println!(
                "audit_scene: {path} `{variant}` seed {seed}, {steps} steps ({hours} h): {} checks and {} \
                 validations audited, {} findings; events {events}",
                a.checks, a.validations, a.findings
            );
            for m in &a.messages {
                println!("  {m}");
            }
            if a.findings == 0 && a.checks >= steps {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("audit_scene: {e}");
            ExitCode::from(1)
        }
    }
}
