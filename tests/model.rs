//! The assembled model on the paper's lattice: connectivity, surface, forces and energies together.

use epithelium::{new_lattice, Kind, LatticeSize, Model, Params};

fn lattice(size: [u32; 4], perturb: f64, seed: u64) -> Model {
    let s = LatticeSize {
        nx: size[0],
        ny: size[1],
        nz: size[2],
        ng: size[3],
    };
    Model::new(new_lattice(s, [perturb; 3], Params::default(), seed).unwrap()).unwrap()
}

/// Each periodic edge `(a, b, b's shift relative to a)` of the triangles, with how many contain it.
fn surface_edges(
    s: &[epithelium::geometry::PeriodicTriangle],
) -> std::collections::HashMap<(u32, u32, [i32; 2]), i32> {
    let mut edges = std::collections::HashMap::new();
    for t in s {
        for k in 0..3 {
            let (a, b) = (
                (t.v[k], t.shift[k]),
                (t.v[(k + 1) % 3], t.shift[(k + 1) % 3]),
            );
            let (a, b) = if a.0 <= b.0 { (a, b) } else { (b, a) };
            *edges
                .entry((a.0, b.0, [b.1[0] - a.1[0], b.1[1] - a.1[1]]))
                .or_insert(0) += 1;
        }
    }
    edges
}

#[test]
fn flat_lattice_surface_is_closed_with_2_nx_ny_triangles() {
    for size in [[8, 10, 2, 1], [12, 14, 3, 1], [6, 4, 2, 2]] {
        let m = lattice(size, 0.0, 1);
        let (nx, ny) = (size[0] as usize, size[1] as usize);
        let s = m.surface();
        assert_eq!(s.len(), 2 * nx * ny, "size {size:?}");
        let kinds = m.tissue().kinds();
        assert!(s
            .iter()
            .all(|t| t.v.iter().all(|&v| kinds[v as usize] == Kind::Epithelial)));
        // Each edge of S^E in exactly two triangles; V - E + F = 0 (a torus).
        let edges = surface_edges(s);
        assert!(edges.values().all(|&c| c == 2), "size {size:?}");
        let v = kinds.iter().filter(|&&k| k == Kind::Epithelial).count();
        assert_eq!(
            v as i64 - edges.len() as i64 + s.len() as i64,
            0,
            "Euler characteristic, size {size:?}"
        );
    }
}

#[test]
fn flat_lattice_feels_no_force() {
    let mut m = lattice([8, 10, 2, 1], 0.0, 1);
    let mut f = vec![[0.0; 3]; m.len()];
    let e = m.forces(&mut f).unwrap();
    let worst = f
        .iter()
        .flat_map(|v| v.iter())
        .fold(0.0f64, |a, &b| a.max(b.abs()));
    assert!(worst < 1e-12, "largest force component {worst}");
    // Springs between layers are not at rest (lengths 0.89 and 1.14 for dz = 0.7384): they balance.
    assert!(e.spring > 0.0, "{e:?}");
    // A flat sheet has G = 0 everywhere, hence no bending energy.
    assert!(e.bending.abs() < 1e-12, "{e:?}");
}

#[test]
fn cell_forces_are_minus_the_energy_gradient() {
    // Central differences of U_s + U_b on cell coordinates, h = 1e-6, on a perturbed lattice.
    let mut m = lattice([8, 10, 2, 1], 0.2, 3);
    let n = m.len();
    let mut f = vec![[0.0; 3]; n];
    m.forces(&mut f).unwrap();
    let pos0 = m.tissue().positions().to_vec();
    let kinds = m.tissue().kinds().to_vec();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    let scale = f
        .iter()
        .flat_map(|v| v.iter())
        .fold(0.0f64, |a, &b| a.max(b.abs()));
    for i in (0..n).filter(|&i| kinds[i] != Kind::Ghost).step_by(7) {
        for d in 0..3 {
            let mut p = pos0.clone();
            p[i][d] += h;
            m.set_positions(&p).unwrap();
            let up = m.energies().unwrap();
            p[i][d] -= 2.0 * h;
            m.set_positions(&p).unwrap();
            let dn = m.energies().unwrap();
            let fd = -((up.spring + up.bending) - (dn.spring + dn.bending)) / (2.0 * h);
            worst = worst.max((fd - f[i][d]).abs() / scale);
        }
    }
    m.set_positions(&pos0).unwrap();
    assert!(worst < 1e-6, "relative error {worst}");
}

/// The maintained connectivity (skin-certified check, in-place flip repair) equals a fresh build of the
/// positions it was refreshed for, at every step, on the relaxing tissues of the relaxation and migration scenes
/// (nodes cross the periodic boundaries, faces flip, the certificate is renewed and patched).
#[test]
fn maintained_connectivity_equals_a_fresh_build_every_step() {
    use epithelium::connectivity::Connectivity;
    for (size, perturb, steps) in [([8, 10, 2, 1], 0.25, 200), ([12, 14, 3, 1], 0.1, 100)] {
        let mut m = lattice(size, perturb, 3);
        let mut repaired = 0;
        for step in 0..steps {
            let before = m.events().repairs;
            // A step refreshes the connectivity for the positions it starts from, then moves the nodes.
            let start = m.tissue().positions().to_vec();
            m.step(1).unwrap();
            repaired += (m.events().repairs > before) as u32;
            let t = m.tissue();
            let c = m.connectivity();
            let fresh = Connectivity::build_with_period(
                &start,
                t.kinds(),
                t.periodic_box(),
                t.params().z_gap,
                Some(c.triangulation().lz()),
            )
            .unwrap();
            // The step ended by wrapping the positions, and the connectivity follows the wraps: express
            // the fresh build's edges in the frame of the wrapped positions.
            let bx = t.periodic_box();
            let w: Vec<[i32; 2]> = start
                .iter()
                .zip(t.positions())
                .map(|(a, b)| {
                    [
                        ((a[0] - b[0]) / bx.lx).round() as i32,
                        ((a[1] - b[1]) / bx.ly).round() as i32,
                    ]
                })
                .collect();
            let mut fresh_edges: Vec<epithelium::geometry::PeriodicEdge> = fresh
                .edges()
                .iter()
                .map(|e| {
                    let (wi, wj) = (w[e.i as usize], w[e.j as usize]);
                    epithelium::geometry::PeriodicEdge {
                        i: e.i,
                        j: e.j,
                        shift: [e.shift[0] + wj[0] - wi[0], e.shift[1] + wj[1] - wi[1]],
                    }
                })
                .collect();
            fresh_edges.sort();
            let only = |a: &[epithelium::geometry::PeriodicEdge],
                        b: &[epithelium::geometry::PeriodicEdge]| {
                a.iter()
                    .filter(|e| !b.contains(e))
                    .copied()
                    .collect::<Vec<_>>()
            };
            assert!(
                fresh_edges == c.edges(),
                "{size:?} step {step}: edges only in the fresh build {:?}, only in the maintained one {:?}",
                only(&fresh_edges, c.edges()),
                only(c.edges(), &fresh_edges)
            );
            assert_eq!(
                fresh.surface().len(),
                c.surface().len(),
                "{size:?} step {step}: S^E triangles"
            );
            assert_eq!(
                fresh.triangulation().tetrahedra().len(),
                c.triangulation().tetrahedra().len(),
                "{size:?} step {step}: tetrahedra"
            );
        }
        let s = m.connectivity().check_stats();
        assert!(
            repaired > 0,
            "{size:?}: no step needed a repair; the test shows nothing"
        );
        assert_eq!(
            m.events().rebuilds,
            0,
            "{size:?}: repairs fell back to rebuilds"
        );
        // The steps above ran through the certificate's selective path, not only full tests (what it
        // saves over a long run is the benchmark's business: examples/skin_profile, epi-bench).
        assert!(
            s.tested * 2 < s.total && s.renewals > 1,
            "{size:?}: the certificate was hardly used ({} of {} tested)",
            s.tested,
            s.total
        );
        eprintln!("{size:?}: {repaired} repaired steps, checks {s:?}");
    }
}

/// Realisation `seed` of variant `variant` of the shipped renewing scene, with `cell_triangulation` set.
fn renewing_model(variant: &str, cell_triangulation: f64, seed: u64) -> Model {
    use epithelium::scene::file::Scene;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/renewing.toml");
    let scene = Scene::load(std::path::Path::new(path)).unwrap();
    let mut v = scene
        .variants
        .iter()
        .find(|v| v.name == variant)
        .unwrap()
        .clone();
    v.params
        .set("cell_triangulation", cell_triangulation)
        .unwrap();
    epithelium::scene::run::build_model(&scene, &v, seed).unwrap()
}

/// Divisions and removals followed incrementally (parents and the dead removed, daughters inserted, no
/// rebuild) give, at every step of a renewing tissue, the connectivity a fresh build of the refreshed
/// positions gives.
#[test]
fn connectivity_after_divisions_and_deaths_equals_a_fresh_build() {
    use epithelium::connectivity::Connectivity;
    // The all-node triangulation's S^E (MODEL.md's) is compared here; the scene's option
    // `cell_triangulation` has its own test (`maintained_cells_only_surface_equals_a_fresh_build`).
    let mut m = renewing_model("base", 0.0, 7);
    let (mut event_steps, mut steps) = (0, 0);
    let done = |m: &epithelium::Model| {
        let e = m.events();
        e.divisions >= 6 && e.apoptotic_removals + e.anoikis_removals >= 3
    };
    while !done(&m) && steps < 5000 {
        let before = m.events();
        let start_ids = m.tissue().ids().to_vec();
        m.step(1).unwrap();
        steps += 1;
        let after = m.events();
        if after.divisions == before.divisions
            && after.apoptotic_removals == before.apoptotic_removals
            && after.anoikis_removals == before.anoikis_removals
        {
            continue;
        }
        event_steps += 1;
        assert_eq!(
            after.rebuilds, 0,
            "step {steps}: the change was rebuilt, not followed"
        );
        assert_ne!(
            start_ids,
            m.tissue().ids(),
            "step {steps}: the node set changed"
        );
        // The step refreshed the followed connectivity for the positions after its events, then moved
        // the nodes; one more refresh (on a copy) brings it to the current positions, where it must be
        // what a fresh build gives.
        let t = m.tissue();
        let mut c = m.connectivity().clone();
        c.refresh(t.positions(), t.kinds()).unwrap();
        let fresh = Connectivity::build_with_period(
            t.positions(),
            t.kinds(),
            t.periodic_box(),
            t.params().z_gap,
            Some(c.triangulation().lz()),
        )
        .unwrap();
        assert!(
            fresh.edges() == c.edges(),
            "step {steps}: edges differ from a fresh build"
        );
        assert_eq!(
            fresh.surface().len(),
            c.surface().len(),
            "step {steps}: S^E"
        );
    }
    assert!(
        done(&m),
        "not enough events in {steps} steps: {:?}",
        m.events()
    );
    eprintln!(
        "{event_steps} event steps in {steps} steps, all followed: {:?}",
        m.events()
    );
}

/// Edges of `S^E` that are not in exactly two of its triangles (0 for a closed surface).
fn open_edges(s: &[epithelium::geometry::PeriodicTriangle]) -> usize {
    surface_edges(s).values().filter(|&&c| c != 2).count()
}

/// The option `cell_triangulation`: on the paper's perturbed relaxation lattices, where a ghost that slips
/// between epithelial cells opens holes in MODEL.md's S^E (taken from the one triangulation of all nodes),
/// the S^E of the cells-only triangulation is a closed surface with `2 Nx Ny` triangles, and the cell-cell
/// edges are those of the cells-only triangulation (ghosts removed some); on the flat lattice both
/// options give the same surface and edges.
#[test]
fn cell_triangulation_closes_the_holes_of_the_all_node_surface() {
    let s = LatticeSize {
        nx: 8,
        ny: 10,
        nz: 2,
        ng: 1,
    };
    let mut on = Params::default();
    on.set("cell_triangulation", 1.0).unwrap();
    assert!(on.set("cell_triangulation", 0.5).is_err());
    let (mut holes_all, mut holes_cells, mut lost_edges) = (0, 0, 0);
    for seed in 1..=5 {
        let a = Model::new(new_lattice(s, [0.25; 3], Params::default(), seed).unwrap()).unwrap();
        let b = Model::new(new_lattice(s, [0.25; 3], on, seed).unwrap()).unwrap();
        assert!(b.connectivity().cell_triangulation() && !a.connectivity().cell_triangulation());
        // b's edges: those with a ghost end from the all-node triangulation, the cell-cell ones from an
        // independent build of the cells alone.
        let t = a.tissue();
        let cells: Vec<usize> = (0..t.len())
            .filter(|&i| t.kinds()[i] != Kind::Ghost)
            .collect();
        let sub = epithelium::connectivity::Connectivity::build(
            &cells.iter().map(|&i| t.positions()[i]).collect::<Vec<_>>(),
            &cells.iter().map(|&i| t.kinds()[i]).collect::<Vec<_>>(),
            t.periodic_box(),
            t.params().z_gap,
        )
        .unwrap();
        let ghost = |e: &epithelium::geometry::PeriodicEdge| {
            t.kinds()[e.i as usize] == Kind::Ghost || t.kinds()[e.j as usize] == Kind::Ghost
        };
        let mut expected: Vec<_> = a.edges().iter().filter(|e| ghost(e)).copied().collect();
        expected.extend(
            sub.edges()
                .iter()
                .map(|e| epithelium::geometry::PeriodicEdge {
                    i: cells[e.i as usize] as u32,
                    j: cells[e.j as usize] as u32,
                    shift: e.shift,
                }),
        );
        expected.sort();
        assert_eq!(b.edges(), expected, "seed {seed}: the edges of the option");
        let cell_cell = |m: &Model| m.edges().iter().filter(|e| !ghost(e)).count();
        lost_edges += cell_cell(&b).saturating_sub(cell_cell(&a));
        holes_all += (open_edges(a.surface()) > 0) as usize;
        holes_cells += (open_edges(b.surface()) > 0) as usize;
        assert_eq!(b.surface().len(), 2 * 8 * 10, "seed {seed}");
        let kinds = b.tissue().kinds();
        assert!(b
            .surface()
            .iter()
            .all(|t| t.v.iter().all(|&v| kinds[v as usize] == Kind::Epithelial)));
    }
    assert!(
        holes_all >= 3,
        "the all-node S^E had holes in only {holes_all} of 5 tissues"
    );
    assert_eq!(holes_cells, 0, "the cells-only S^E had holes");
    assert!(
        lost_edges > 0,
        "ghosts never removed a cell-cell edge: the option changes nothing here"
    );
    // The flat lattice: the same triangles and edges either way.
    let a = Model::new(new_lattice(s, [0.0; 3], Params::default(), 1).unwrap()).unwrap();
    let b = Model::new(new_lattice(s, [0.0; 3], on, 1).unwrap()).unwrap();
    assert_eq!(a.surface(), b.surface());
    assert_eq!(a.edges(), b.edges());
}

/// With `cell_triangulation` on, the maintained edges and cells-only S^E (refreshed every step, following the
/// divisions and deaths incrementally) is the S^E of a fresh build, at every 10th step of a renewing
/// deformable tissue with divisions and deaths, and was never rebuilt.
#[test]
fn maintained_cells_only_surface_equals_a_fresh_build() {
    let mut m = renewing_model("deformable", 1.0, 7);
    let mut event_steps = 0;
    for step in 0..600 {
        let before = m.events();
        m.step(1).unwrap();
        let after = m.events();
        event_steps += (after.divisions + after.apoptotic_removals + after.anoikis_removals
            > before.divisions + before.apoptotic_removals + before.anoikis_removals)
            as usize;
        if step % 10 != 0 {
            continue;
        }
        let t = m.tissue();
        let mut c = m.connectivity().clone();
        c.refresh(t.positions(), t.kinds()).unwrap();
        let fresh = Model::new(t.clone()).unwrap();
        assert_eq!(
            c.surface(),
            fresh.surface(),
            "step {step}: the maintained cells-only S^E differs from a fresh build"
        );
        assert!(
            c.edges() == fresh.edges(),
            "step {step}: the maintained edges differ from a fresh build"
        );
        assert_eq!(open_edges(c.surface()), 0, "step {step}: S^E has holes");
    }
    assert!(event_steps >= 3, "only {event_steps} event steps");
    assert_eq!(
        m.connectivity().cell_triangulation_rebuilds(),
        Some(0),
        "the cells-only triangulation was rebuilt instead of following the events"
    );
}

/// `Model::step_times` splits the wall time of stepping by stage: each stage a scene switches on is
/// counted, the four add up to no more than the wall time of the calls, and a scene without turnover
/// spends next to nothing on events.
#[test]
fn step_times_split_the_wall_time_by_stage() {
    for (turnover, seed) in [(true, 3), (false, 3)] {
        let mut m = renewing_model("deformable", 1.0, seed);
        if !turnover {
            let mut o = *m.options();
            o.turnover = Default::default();
            m.set_options(o).unwrap();
        }
        let t0 = std::time::Instant::now();
        m.step(300).unwrap();
        let wall = t0.elapsed().as_secs_f64();
        let s = m.step_times();
        let sum = s.events + s.connectivity + s.forces + s.integration;
        assert!(
            s.connectivity > 0.0 && s.forces > 0.0 && s.integration > 0.0,
            "{s:?}"
        );
        assert!(sum <= wall * (1.0 + 1e-9), "{s:?} sum {sum} > wall {wall}");
        assert!(sum > 0.5 * wall, "{s:?} sum {sum} against wall {wall}");
        if turnover {
            assert!(s.events > 0.0 && m.events().divisions > 0, "{s:?}");
        } else {
            assert_eq!(m.events().divisions, 0);
            assert!(s.events < 0.01 * sum, "no turnover, yet {s:?}");
        }
    }
}

/// `cell_triangulation_lz`: the z period of the cells-only triangulation when the option is on (at least
/// the cells' z extent plus the gap), none when it is off.
#[test]
fn cells_only_triangulation_reports_its_z_period() {
    let m = renewing_model("deformable", 1.0, 2);
    let t = m.tissue();
    let (lo, hi) = t
        .positions()
        .iter()
        .zip(t.kinds())
        .filter(|(_, k)| k.is_cell())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (p, _)| {
            (a.min(p[2]), b.max(p[2]))
        });
    let lz = m.connectivity().cell_triangulation_lz().unwrap();
    assert!(
        lz >= hi - lo + t.params().z_gap - 1e-9,
        "lz {lz}, cells' z {lo}..{hi}"
    );
    assert!(renewing_model("deformable", 0.0, 2)
        .connectivity()
        .cell_triangulation_lz()
        .is_none());
}

/// The rest lengths the forces read (`fill_rest_lengths`, which runs the rule only for the edges at an
/// apoptotic cell or a young sister) equal the rule of `forces::rest_length` run on every edge, bit for
/// bit, at every step of a renewing tissue with divisions and apoptosis; and the steps with some special
/// edge are most of them.
#[test]
fn rest_lengths_at_special_ends_only_equal_the_rule_on_every_edge() {
    use epithelium::forces::rest_length::{rest_length, EndState, RestLengthParams};
    use epithelium::forces::NodeKind;
    use epithelium::tissue::CellState;
    let mut m = renewing_model("deformable", 1.0, 3);
    let (mut special_steps, mut special_edges, mut rest) = (0, 0usize, Vec::new());
    for _ in 0..1500 {
        m.step(1).unwrap();
        let (t, conn) = (m.tissue(), m.connectivity());
        let p = t.params();
        let rp = RestLengthParams {
            t_grow: p.growth_time,
            division_separation: p.division_separation,
        };
        let end = |i: usize| EndState {
            kind: match t.kinds()[i] {
                Kind::Ghost => NodeKind::Ghost,
                Kind::Stromal => NodeKind::Stromal,
                Kind::Epithelial => NodeKind::Epithelial,
            },
            apoptosis_time: (t.states()[i] == CellState::Apoptotic)
                .then(|| t.time() - t.apoptosis_start()[i]),
        };
        epithelium::mechanics::fill_rest_lengths(t, conn, &mut rest);
        assert_eq!(rest.len(), conn.edges().len());
        let mut special = 0;
        for (e, edge) in conn.edges().iter().enumerate() {
            let (i, j) = (edge.i as usize, edge.j as usize);
            let sisters = t.sisters()[i] == t.ids()[j] && t.sisters()[j] == t.ids()[i];
            let want =
                p.rest_length * rest_length(end(i), end(j), sisters.then(|| t.ages()[i]), &rp);
            assert_eq!(
                rest[e].to_bits(),
                want.to_bits(),
                "edge {e} at t = {}",
                t.time()
            );
            special += usize::from(want != p.rest_length);
        }
        special_steps += usize::from(special > 0);
        special_edges += special;
    }
    // Not a vacuous comparison: sisters and apoptotic cells were there most of the time.
    assert!(
        special_steps > 1000,
        "{special_steps} steps with a special edge"
    );
    assert!(
        special_edges > 10_000,
        "{special_edges} special edges in all"
    );
}

/// The option `bending_supplement`: the model's force is the springs' plus the supplement's bending force
/// (the bending kernel with `BendingForm::Supplement` on the model's `S^E`, added onto the spring forces
/// as the model adds it: the same bits), the energies are the exact model's (`U_b` is still the
/// potential's value), the force differs from the exact one; a value other than 0 or 1 is refused.
#[test]
fn bending_supplement_swaps_the_bending_force_only() {
    use epithelium::forces::bending::{bending_forces, BendingForm, BendingParams};
    use epithelium::mechanics::bending_params;
    let mut on = Params::default();
    assert!(on.set("bending_supplement", 0.5).is_err());
    assert!(on.set("bending_supplement", -1.0).is_err());
    assert_eq!(on, Params::default(), "a refused value changes nothing");
    on.set("bending_supplement", 1.0).unwrap();
    let mut springs_only = Params::default();
    springs_only.set("beta", 0.0).unwrap();
    let s = LatticeSize {
        nx: 8,
        ny: 10,
        nz: 2,
        ng: 1,
    };
    let bits = |f: &[[f64; 3]]| f.iter().map(|v| v.map(f64::to_bits)).collect::<Vec<_>>();
    for seed in 1..=3 {
        let model = |p: Params| Model::new(new_lattice(s, [0.25; 3], p, seed).unwrap()).unwrap();
        let (mut exact, mut supp, mut springs) =
            (model(Params::default()), model(on), model(springs_only));
        let n = exact.len();
        let (mut fe, mut fs, mut fsp) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        let ue = exact.forces(&mut fe).unwrap();
        let us = supp.forces(&mut fs).unwrap();
        springs.forces(&mut fsp).unwrap();
        assert_eq!(ue.spring.to_bits(), us.spring.to_bits());
        assert_eq!(ue.bending.to_bits(), us.bending.to_bits());
        let t = supp.tissue();
        let bp = BendingParams {
            form: BendingForm::Supplement,
            ..bending_params(t.params())
        };
        let (mut g, mut a, mut c) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
        let mut want = fsp.clone();
        bending_forces(
            t.positions(),
            &t.periodic_box(),
            supp.surface(),
            &bp,
            &mut g,
            &mut a,
            &mut c,
            &mut want,
        )
        .unwrap();
        assert_eq!(bits(&fs), bits(&want), "seed {seed}");
        let gap = fe
            .iter()
            .zip(&fs)
            .flat_map(|(x, y)| (0..3).map(move |d| (x[d] - y[d]).abs()))
            .fold(0.0f64, f64::max);
        assert!(gap > 1e-3, "seed {seed}: the forces differ by {gap} only");
    }
}

/// The option `bending_closed_stars`: the model's force is the springs' plus the bending force of the
/// potential without the vertices whose star in `S^E` is open (the mask of `open_star_vertices` on the
/// model's surface: the same bits), and so is the energy; on the 0.25-perturbed lattice, whose
/// one-triangulation `S^E` has holes, the force differs from MODEL.md's; where the surface is closed it
/// is MODEL.md's to the bit. After steps that change the surface the mask follows it (the forces equal
/// those of a fresh model at the same positions). A value other than 0 or 1 is refused.
#[test]
fn bending_closed_stars_leaves_out_the_rims_of_holes() {
    use epithelium::forces::bending::{
        bending_energy_masked, bending_forces_masked, open_star_vertices,
    };
    use epithelium::mechanics::bending_params;
    let mut on = Params::default();
    assert!(on.set("bending_closed_stars", 0.5).is_err());
    assert_eq!(on, Params::default(), "a refused value changes nothing");
    on.set("bending_closed_stars", 1.0).unwrap();
    let mut springs_only = on;
    springs_only.set("beta", 0.0).unwrap();
    let s = LatticeSize {
        nx: 8,
        ny: 10,
        nz: 2,
        ng: 1,
    };
    let bits = |f: &[[f64; 3]]| f.iter().map(|v| v.map(f64::to_bits)).collect::<Vec<_>>();
    let (mut with_holes, mut closed) = (0, 0);
    for seed in 1..=4 {
        for amp in [0.25, 0.02] {
            let model = |p: Params| Model::new(new_lattice(s, [amp; 3], p, seed).unwrap()).unwrap();
            let (mut exact, mut masked, mut springs) =
                (model(Params::default()), model(on), model(springs_only));
            let n = masked.len();
            let (mut fe, mut fm, mut fsp) =
                (vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
            exact.forces(&mut fe).unwrap();
            let um = masked.forces(&mut fm).unwrap();
            springs.forces(&mut fsp).unwrap();
            let t = masked.tissue();
            let (mut keys, mut skip) = (Vec::new(), Vec::new());
            open_star_vertices(n, masked.surface(), &mut keys, &mut skip).unwrap();
            let bp = bending_params(t.params());
            let (mut g, mut a, mut c) = (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n]);
            let mut want = fsp.clone();
            let ub = bending_forces_masked(
                t.positions(),
                &t.periodic_box(),
                masked.surface(),
                &bp,
                Some(&skip),
                &mut g,
                &mut a,
                &mut c,
                &mut want,
            )
            .unwrap();
            assert_eq!(bits(&fm), bits(&want), "seed {seed} amplitude {amp}");
            assert_eq!(um.bending.to_bits(), ub.to_bits());
            let eb = bending_energy_masked(
                t.positions(),
                &t.periodic_box(),
                masked.surface(),
                &bp,
                Some(&skip),
                &mut g,
                &mut a,
            )
            .unwrap();
            assert_eq!(masked.energies().unwrap().bending.to_bits(), eb.to_bits());
            if skip.iter().any(|&o| o) {
                with_holes += 1;
                assert_ne!(
                    bits(&fe),
                    bits(&fm),
                    "seed {seed} amplitude {amp}: the rims count"
                );
            } else {
                closed += 1;
                assert_eq!(
                    bits(&fe),
                    bits(&fm),
                    "seed {seed} amplitude {amp}: a closed surface"
                );
            }
        }
    }
    assert!(
        with_holes > 0 && closed > 0,
        "{with_holes} tissues with holes, {closed} without"
    );
    // The mask follows the surface through the steps: the model's bending energy (from its cached
    // mask) is the kernel's with the mask found afresh on the model's current surface.
    let mut m = Model::new(new_lattice(s, [0.25; 3], on, 1).unwrap()).unwrap();
    let (mut changed, mut open_counts) = (0, std::collections::BTreeSet::new());
    let mut last = m.surface().to_vec();
    for block in 0..30 {
        m.step(10).unwrap();
        if m.surface() != last.as_slice() {
            changed += 1;
            last = m.surface().to_vec();
        }
        let n = m.len();
        let (mut keys, mut skip) = (Vec::new(), Vec::new());
        open_star_vertices(n, m.surface(), &mut keys, &mut skip).unwrap();
        open_counts.insert(skip.iter().filter(|&&o| o).count());
        let t = m.tissue();
        let (mut g, mut a) = (vec![0.0; n], vec![0.0; n]);
        let eb = bending_energy_masked(
            t.positions(),
            &t.periodic_box(),
            m.surface(),
            &bending_params(t.params()),
            Some(&skip),
            &mut g,
            &mut a,
        )
        .unwrap();
        assert_eq!(
            m.energies().unwrap().bending.to_bits(),
            eb.to_bits(),
            "block {block}"
        );
    }
    assert!(
        open_counts.len() > 1,
        "the holes never changed: {open_counts:?}"
    );
    assert!(changed > 0, "the surface never changed");
}

/// The options `stroma_fixed_z` and `stroma_fixed`: with the first, stromal cells keep their heights to
/// the bit (with the z anchor on, which moves every other node, and with Heun's method, whose stages see
/// the constraint too) while they move in x and y; with the second they do not move at all; the
/// epithelium moves in z either way; off, the stroma moves in z. A value other than 0 or 1 is refused.
#[test]
fn stroma_fixed_z_keeps_stromal_heights() {
    use epithelium::integrate::Method;
    use epithelium::model::StepOptions;
    let mut on = Params::default();
    assert!(on.set("stroma_fixed_z", 2.0).is_err());
    assert!(on.set("stroma_fixed", 0.5).is_err());
    let mut rigid = on;
    rigid.set("stroma_fixed", 1.0).unwrap();
    on.set("stroma_fixed_z", 1.0).unwrap();
    let s = LatticeSize {
        nx: 8,
        ny: 10,
        nz: 3,
        ng: 1,
    };
    for (p, fixed) in [(on, true), (Params::default(), false), (rigid, true)] {
        let whole = p.stroma_fixed == 1.0;
        for method in [Method::Euler, Method::Heun] {
            let mut m = Model::new(new_lattice(s, [0.1; 3], p, 5).unwrap()).unwrap();
            m.set_options(StepOptions {
                z_anchor: true,
                ..*m.options()
            })
            .unwrap();
            m.set_method(method).unwrap();
            let start = m.tissue().positions().to_vec();
            m.step(100).unwrap();
            let (kinds, now) = (m.tissue().kinds(), m.tissue().positions());
            let moved = |k: Kind, d: usize| {
                (0..now.len())
                    .filter(|&i| kinds[i] == k)
                    .map(|i| (now[i][d] - start[i][d]).abs())
                    .fold(0.0, f64::max)
            };
            if whole {
                assert_eq!(
                    moved(Kind::Stromal, 0) + moved(Kind::Stromal, 1),
                    0.0,
                    "{method:?}"
                );
            } else {
                assert!(moved(Kind::Stromal, 0) > 1e-4 && moved(Kind::Stromal, 1) > 1e-4);
            }
            assert!(moved(Kind::Epithelial, 2) > 1e-4);
            if fixed {
                assert_eq!(moved(Kind::Stromal, 2), 0.0, "{method:?}");
            } else {
                assert!(moved(Kind::Stromal, 2) > 1e-4, "{method:?}");
            }
        }
    }
}
