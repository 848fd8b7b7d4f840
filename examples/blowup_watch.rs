//! Diagnostic: restores a checkpoint (`examples/steps_from save ...`) and steps one step at a time,
//! printing every step where the largest model force would move a node more than 0.02 CD in a step,
//! with that node's kind, `A_j` and `G_j`, the epithelium's smallest `A_j` and largest `|G_j|`, how many
//! `S^E` edges are open (not in exactly two `S^E` triangles) and whether the node is on one; and the
//! step refused, if one is. It shows how a deformable run ends (README, "Closed-star bending and a fixed
//! stroma": the rim of an `S^E` hole drawn into a cone).
//! Run: cargo run --release --example steps_from -- save SCENE VARIANT HOURS /tmp/s.ckpt
//!      cargo run --release --example blowup_watch -- /tmp/s.ckpt STEPS
use epithelium::model::Model;
use epithelium::Kind;
use std::collections::HashMap;
use std::process::ExitCode;

fn main() -> ExitCode {
    let a: Vec<String> = std::env::args().collect();
    if a.len() != 3 {
        eprintln!("usage: blowup_watch FILE STEPS");
        return ExitCode::from(2);
    }
    match run(&a[1], &a[2]) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("blowup_watch: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The `S^E` edges (nodes and relative shift) that are not in exactly two of its triangles.
fn open_edges(m: &Model) -> Vec<(u32, u32)> {
    let mut c: HashMap<(u32, u32, [i32; 2]), u32> = HashMap::new();
    for t in m.surface() {
        for k in 0..3 {
            let (a, b) = (
                (t.v[k], t.shift[k]),
                (t.v[(k + 1) % 3], t.shift[(k + 1) % 3]),
            );
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            *c.entry((a.0, b.0, [b.1[0] - a.1[0], b.1[1] - a.1[1]]))
                .or_insert(0) += 1;
        }
    }
    c.into_iter()
        .filter(|&(_, n)| n != 2)
        .map(|(e, _)| (e.0, e.1))
        .collect()
}

fn run(file: &str, steps: &str) -> Result<(), String> {
    let bytes = std::fs::read(file).map_err(|e| format!("{file}: {e}"))?;
    let (mut m, _) = Model::restore(&bytes).map_err(|e| format!("{file}: {e}"))?;
    let steps: u64 = steps
        .parse()
        .map_err(|_| format!("STEPS `{steps}` is not a whole number"))?;
    let h = m.tissue().params().dt / m.tissue().params().nu;
    for s in 0..steps {
        let n = m.len();
        let mut f = vec![[0.0; 3]; n];
        m.forces(&mut f).map_err(|e| e.to_string())?;
        let (mut g, mut area) = (vec![0.0; n], vec![0.0; n]);
        m.curvature(&mut g, &mut area).map_err(|e| e.to_string())?;
        let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let (i, fmax) = f
            .iter()
            .map(|v| norm(*v))
            .enumerate()
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let kinds = m.tissue().kinds().to_vec();
        let epithelial = || (0..n).filter(|&j| kinds[j] == Kind::Epithelial);
        let min_a = epithelial().map(|j| area[j]).fold(f64::INFINITY, f64::min);
        let max_g = epithelial().map(|j| g[j].abs()).fold(0.0, f64::max);
        let open = open_edges(&m);
        let on_open = open.iter().any(|e| e.0 as usize == i || e.1 as usize == i);
        let p = m.tissue().positions()[i];
        let r = m.step(1);
        if fmax * h > 0.02 || r.is_err() {
            println!(
                "t = {:.3} h, step {s}: max |F| {fmax:.3e} at node {i} ({:?}, A {:.3e}, G {:.3e}, at \
                 [{:.3}, {:.3}, {:.3}]); epithelial min A {min_a:.3e}, max |G| {max_g:.3e}; {} open S^E \
                 edges, the node on one: {on_open}; {}",
                m.tissue().time(),
                kinds[i],
                area[i],
                g[i],
                p[0],
                p[1],
                p[2],
                open.len(),
                match &r {
                    Ok(()) => "ok".to_string(),
                    Err(e) => format!("refused: {e}"),
                }
            );
        }
        if r.is_err() {
            break;
        }
    }
    Ok(())
}
