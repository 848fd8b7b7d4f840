//! Diagnostic: runs one variant of a scene and prints, every `every` hours, whether the epithelial surface
//! S^E (MODEL.md, from the one triangulation of all nodes) is a closed surface, its open edges, the
//! largest |G_j|, and the cell counts; on a failed step, the state just before it.
//! Run: cargo run --release --example surface_watch -- scenes/migration.toml deformable 30 0.5
use epithelium::scene::file::Scene;
use epithelium::scene::run::build_model;
use epithelium::{Kind, Model};
use std::collections::HashMap;

/// (triangles, epithelial vertices on S^E, edges not in exactly two triangles).
fn surface_stats(m: &Model) -> (usize, usize, usize) {
    let mut c: HashMap<(u32, u32, [i32; 2]), i32> = HashMap::new();
    let mut verts = std::collections::BTreeSet::new();
    for t in m.surface() {
        for k in 0..3 {
            verts.insert(t.v[k]);
            let (a, b) = (
                (t.v[k], t.shift[k]),
                (t.v[(k + 1) % 3], t.shift[(k + 1) % 3]),
            );
            let (a, b) = if a.0 <= b.0 { (a, b) } else { (b, a) };
            *c.entry((a.0, b.0, [b.1[0] - a.1[0], b.1[1] - a.1[1]]))
                .or_insert(0) += 1;
        }
    }
    (
        m.surface().len(),
        verts.len(),
        c.values().filter(|&&v| v != 2).count(),
    )
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = Scene::load(std::path::Path::new(&a[1])).unwrap();
    let v = scene.variant(&a[2]).unwrap().clone();
    let hours: f64 = a[3].parse().unwrap();
    let every: f64 = a[4].parse().unwrap();
    let mut m = build_model(&scene, &v, scene.seed).unwrap();
    let k = (every / v.params.dt).round() as u64;
    let n = (hours / every).round() as u64;
    for _ in 0..n {
        let before = m.checkpoint(Vec::new());
        if let Err(e) = m.step(k) {
            let restore = |b: &[u8]| {
                let mut m = Model::restore(b).unwrap().0;
                m.set_method(v.method).unwrap();
                m
            };
            let mut m = restore(&before);
            println!("failed after t = {:.3} h: {e}", m.tissue().time());
            // Replay step by step to the failing step and report around it.
            loop {
                let snap = m.checkpoint(Vec::new());
                if m.step(1).is_err() {
                    let prev = restore(&snap);
                    let (tris, verts, open) = surface_stats(&prev);
                    let nn = prev.len();
                    let (mut g, mut ar) = (vec![0.0; nn], vec![0.0; nn]);
                    prev.curvature(&mut g, &mut ar).unwrap();
                    let (j, gmax) =
                        g.iter()
                            .enumerate()
                            .fold(
                                (0, 0.0f64),
                                |b, (i, x): (usize, &f64)| {
                                    if x.abs() > b.1 {
                                        (i, x.abs())
                                    } else {
                                        b
                                    }
                                },
                            );
                    println!(
                        "last good step t = {:.4} h: {tris} S^E triangles on {verts} vertices, {open} open edges, max |G| {gmax:.3e} at node {j} (z {:.3})",
                        prev.tissue().time(),
                        prev.tissue().positions()[j][2]
                    );
                    return;
                }
            }
        }
        let (tris, verts, open) = surface_stats(&m);
        let nn = m.len();
        let (mut g, mut ar) = (vec![0.0; nn], vec![0.0; nn]);
        m.curvature(&mut g, &mut ar).unwrap();
        let gmax = g.iter().fold(0.0f64, |b, x| b.max(x.abs()));
        let t = m.tissue();
        let epi = t.kinds().iter().filter(|k| **k == Kind::Epithelial).count();
        let (mut zmin, mut zmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..nn {
            if t.kinds()[i] == Kind::Epithelial {
                zmin = zmin.min(t.positions()[i][2]);
                zmax = zmax.max(t.positions()[i][2]);
            }
        }
        println!(
            "t {:7.2} h  epithelial {epi:4}  S^E {tris:4} tris / {verts:4} verts, {open:3} open edges  max|G| {gmax:9.3e}  z range {:.3}",
            t.time(),
            zmax - zmin
        );
    }
}
