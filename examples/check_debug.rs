use epithelium::connectivity::Connectivity;
use epithelium::{new_lattice, LatticeSize, Params};
fn main() {
    for p in [0.0, 1e-9, 0.1] {
        let t = new_lattice(
            LatticeSize {
                nx: 8,
                ny: 10,
                nz: 2,
                ng: 1,
            },
            [p; 3],
            Params::default(),
            1,
        )
        .unwrap();
        let mut c = Connectivity::build(t.positions(), t.kinds(), t.periodic_box(), 3.0).unwrap();
        let ok = c.is_delaunay(t.positions());
        let v = c.triangulation().validate(t.positions());
        println!("perturb {p}: is_delaunay right after build = {ok}; validate = {v:?}");
    }
}
