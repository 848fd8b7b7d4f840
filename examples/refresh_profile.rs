//! Where the connectivity refresh of a [12,14,3,1] step goes. Run: cargo run --release --example refresh_profile
use epithelium::connectivity::{epithelial_surface, Connectivity};
use epithelium::{new_lattice, LatticeSize, Model, Params};
use std::time::Instant;
fn main() {
    let t = new_lattice(
        LatticeSize {
            nx: 12,
            ny: 14,
            nz: 3,
            ng: 1,
        },
        [0.1; 3],
        Params::default(),
        1,
    )
    .unwrap();
    let mut m = Model::new(t).unwrap();
    m.step(20).unwrap();
    let (mut a, mut b, mut c, mut d, mut e) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let n = 30;
    for _ in 0..n {
        // Move the nodes one step without refreshing: take forces and apply them by hand.
        let mut f = vec![[0.0; 3]; m.len()];
        m.forces(&mut f).unwrap();
        let bx = m.tissue().periodic_box();
        let pos: Vec<_> = m
            .tissue()
            .positions()
            .iter()
            .zip(&f)
            .map(|(p, v)| {
                bx.wrap([
                    p[0] + 0.0005 * v[0],
                    p[1] + 0.0005 * v[1],
                    p[2] + 0.0005 * v[2],
                ])
                .0
            })
            .collect();
        let mut conn: Connectivity = m.connectivity().clone();
        let t0 = Instant::now();
        let ok = conn.is_delaunay(&pos);
        a += t0.elapsed().as_secs_f64();
        let mut tri = conn.triangulation().clone();
        let t0 = Instant::now();
        let tri2 = tri.clone();
        b += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let out = tri.update(&pos).unwrap();
        c += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let _edges = tri.periodic_edges();
        d += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let _s = epithelial_surface(&tri, m.tissue().kinds());
        e += t0.elapsed().as_secs_f64();
        drop(tri2);
        let _ = (ok, out);
        m.step(1).unwrap();
    }
    let us = |x: f64| x / n as f64 * 1e6;
    println!("is_delaunay {:.0} us, clone {:.0} us, update {:.0} us, periodic_edges {:.0} us, surface {:.0} us", us(a), us(b), us(c), us(d), us(e));
}
