//! Issue 7's memory budget, guarded: what the model keeps on the heap (`Model::heap_parts`, the list
//! `epi-bench --only memory` prints) stays under 1 KiB per node on the `[44,46,3,1]` sheet (10,120
//! nodes) after the scale section's 12 steps. It was 1143 B per node at 10^5 nodes at session 15's end
//! and 926 after session 16; the resident memory, measured by `epi-bench --only scale` (not here: a
//! timed or process-level figure is a benchmark's), is this plus the allocator's free chunks.

use epithelium::{new_lattice, LatticeSize, Model, Params};

#[test]
fn the_models_heap_stays_under_a_kibibyte_per_node() {
    let size = LatticeSize {
        nx: 44,
        ny: 46,
        nz: 3,
        ng: 1,
    };
    let t = new_lattice(size, [0.1; 3], Params::default(), 1).expect("lattice");
    let mut m = Model::new(t).expect("model");
    m.step(12).expect("12 steps");
    let n = m.len();
    let parts = m.heap_parts();
    let per_node = |name: &str| {
        parts
            .parts
            .iter()
            .filter(|(k, _)| k == name)
            .map(|(_, b)| *b as f64)
            .sum::<f64>()
            / n as f64
    };
    // The inventory sees the large arrays (so that a budget met by forgetting one fails): the
    // positions, the tetrahedra, the adjacency, the certificate's tolerances, the edges.
    for (name, at_least) in [
        ("tissue.pos", 24.0),
        ("conn.tri.tets.nodes", 80.0),
        ("conn.tri.adjacent.nodes", 80.0),
        ("conn.cert.tol", 40.0),
        ("conn.edges", 80.0),
    ] {
        let b = per_node(name);
        assert!(
            b >= at_least,
            "{name}: {b:.1} B per node, expected at least {at_least} (is it still counted?)"
        );
    }
    let total = parts.total() as f64 / n as f64;
    let mut largest = parts.parts.clone();
    largest.sort_by_key(|p| std::cmp::Reverse(p.1));
    assert!(
        total <= 1024.0,
        "{total:.1} B per node on the heap; the largest: {:?}",
        &largest[..8.min(largest.len())]
    );
}
