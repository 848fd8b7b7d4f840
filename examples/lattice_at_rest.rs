//! Issue 6's hard case, in full: the exact unperturbed `[8,10,2,1]` lattice, no turnover, forward Euler at
//! `dt = 0.001 h` for 1000 h (10^6 steps). It must stay flat and at rest: no node drifts more than 1e-9 CD
//! from where it started, mean |G| stays below 1e-9, and the connectivity never changes (no repair, no
//! rebuild). Prints the drift every 100 h and exits with status 1 if any bound is broken.
//! `scripts/test.sh` runs it (release build, about a minute); by hand:
//! `cargo run --release --example lattice_at_rest [HOURS]`.
use epithelium::scene::run::sample;
use epithelium::{new_lattice, LatticeSize, Model, Params};

fn main() {
    let hours: f64 = std::env::args()
        .nth(1)
        .map(|h| h.parse().expect("HOURS must be a number"))
        .unwrap_or(1000.0);
    let size = LatticeSize {
        nx: 8,
        ny: 10,
        nz: 2,
        ng: 1,
    };
    let p = Params::default();
    let mut m = Model::new(new_lattice(size, [0.0; 3], p, 1).expect("lattice")).expect("model");
    let r0 = m.tissue().positions().to_vec();
    let e0 = m.events();
    let per_report = (100.0 / p.dt).round() as u64;
    let total = (hours / p.dt).round() as u64;
    let start = std::time::Instant::now();
    let mut done = 0u64;
    let mut failed = Vec::new();
    while done < total {
        let k = per_report.min(total - done);
        if let Err(e) = m.step(k) {
            println!(
                "lattice_at_rest: step failed at t = {} h: {e}",
                m.tissue().time()
            );
            std::process::exit(1);
        }
        done += k;
        let drift = r0
            .iter()
            .zip(m.tissue().positions())
            .flat_map(|(a, b)| (0..3).map(move |d| (a[d] - b[d]).abs()))
            .fold(0.0f64, f64::max);
        let s = sample(&mut m).expect("sample");
        println!(
            "t = {:6.0} h ({done} steps): drift {drift:.3e} CD, mean |G| {:.3e}, z range {:.3e}, {:.1} s",
            m.tissue().time(),
            s.mean_abs_g,
            s.z_range,
            start.elapsed().as_secs_f64()
        );
        if drift >= 1e-9 {
            failed.push(format!(
                "drift {drift:e} >= 1e-9 at t = {} h",
                m.tissue().time()
            ));
        }
        if s.mean_abs_g >= 1e-9 {
            failed.push(format!("mean |G| {:e} >= 1e-9", s.mean_abs_g));
        }
        if m.events() != e0 {
            failed.push(format!("the connectivity changed: {:?}", m.events()));
        }
        if !failed.is_empty() {
            break;
        }
    }
    if failed.is_empty() {
        println!(
            "lattice_at_rest: {hours} h ({total} steps) at rest within 1e-9 CD: passed ({:.1} s)",
            start.elapsed().as_secs_f64()
        );
    } else {
        println!("lattice_at_rest: FAILED: {}", failed.join("; "));
        std::process::exit(1);
    }
}
