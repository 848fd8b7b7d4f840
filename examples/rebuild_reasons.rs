//! Why the connectivity refresh falls back to rebuilds on a scene. Run:
//! cargo run --release --example rebuild_reasons -- scenes/migration.toml fixed 2000
use epithelium::delaunay::UpdateOutcome;
use epithelium::scene::file::Scene;
use epithelium::scene::run::build_model;
use std::collections::BTreeMap;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&a[1]).unwrap();
    let scene = Scene::parse(&text, &a[1]).unwrap();
    let v = scene.variant(&a[2]).unwrap();
    let steps: usize = a[3].parse().unwrap();
    let mut m = build_model(&scene, v, 1).unwrap();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let t0 = std::time::Instant::now();
    let mut at = Vec::new();
    for step in 0..steps {
        let mut c = m.connectivity().clone();
        let out = c
            .refresh(m.tissue().positions(), m.tissue().kinds())
            .unwrap();
        let key = match out {
            UpdateOutcome::Kept => "kept".to_string(),
            UpdateOutcome::Repaired { .. } => "repaired".to_string(),
            UpdateOutcome::Rebuilt(r) => {
                at.push(step);
                format!("rebuilt {r:?}")
            }
        };
        *reasons.entry(key).or_default() += 1;
        m.step(1).unwrap();
    }
    println!("rebuilt at steps {at:?}");
    println!(
        "{:?} in {:.1} s; events {:?}; checks {:?}",
        reasons,
        t0.elapsed().as_secs_f64(),
        m.events(),
        m.connectivity().check_stats()
    );
}
