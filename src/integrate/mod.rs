//! Time stepping: one step is the pipeline of MODEL.md, in the published runs' order —
//! removals (killers, anoikis), divisions, connectivity update, forces, move, boundary conditions (wrap,
//! pins), `t += dt`.
//!
//! Forward Euler (the default): `r <- r + (dt / nu) F`, with `F` the model forces plus every user force; the
//! other methods (Heun, RK4, Bogacki–Shampine 3(2), capped Euler) are in [`methods`] and keep the same event
//! grid. A step that fails (a user callback returns non-zero, a force or a new position is not finite, a
//! node would move more than the displacement bound, the connectivity cannot be rebuilt) is undone: the
//! tissue is exactly as it was before that step. Only what the scene switched on runs.

use rand::Rng;

pub mod methods;
pub(crate) use methods::RkWork;
pub use methods::{Method, METHOD_NAMES};

use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::lifecycle::{daughter_positions, division_plane, region, Proliferation, Region};
use crate::mechanics::surface_areas;
use crate::model::Model;
use crate::params::StromaHold;
use crate::tissue::{draw_cycle, CellState, Daughter, Kind};

/// Counts of events since creation (`epi_events` in the C ABI).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventCounts {
    pub divisions: u64,
    /// Cells that entered apoptosis (renewal and density-dependent death).
    pub apoptosis_onsets: u64,
    /// Apoptotic cells removed at the end of apoptosis.
    pub apoptotic_removals: u64,
    pub anoikis_removals: u64,
    /// Full connectivity rebuilds (after topology changes, or when flips could not repair a move).
    pub rebuilds: u64,
    /// Moves after which the connectivity was repaired by flips.
    pub repairs: u64,
}

/// Wall time spent by stepping since creation, by stage (seconds; diagnostics for benchmarks, never read
/// by the model). `connectivity` is the connectivity updates (refreshes and rebuilds), `forces` the force
/// evaluations (model and user forces), `events` the turnover stage (deciding and applying divisions and
/// removals, following them in the connectivity, the snapshot that makes the step undoable),
/// `integration` the rest of the move (the update of the positions, boundary conditions, checks).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepTimes {
    pub events: f64,
    pub connectivity: f64,
    pub forces: f64,
    pub integration: f64,
}

/// What the event stage of one step decided, on the indices at the start of the step.
#[derive(Default)]
struct Plan {
    remove: Vec<bool>,
    anoikis: u64,
    apoptotic_removals: u64,
    onsets: Vec<usize>,
    divisions: Vec<(usize, Daughter, Daughter)>,
}

/// The indices of the edges of a connectivity that join an epithelial and a stromal cell, made again
/// when the connectivity's generation or the node kinds change.
#[derive(Clone, Debug, Default)]
pub(crate) struct MixedEdges {
    generation: Option<u64>,
    kinds: Vec<Kind>,
    edges: Vec<u32>,
}

impl MixedEdges {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("kinds", &self.kinds);
        p.vec("edges", &self.edges);
    }

    fn of(&mut self, conn: &crate::connectivity::Connectivity, kinds: &[Kind]) -> &[u32] {
        if self.generation != Some(conn.generation()) || self.kinds != kinds {
            self.edges.clear();
            for (k, e) in conn.edges().iter().enumerate() {
                let (ki, kj) = (kinds[e.i as usize], kinds[e.j as usize]);
                if (ki == Kind::Stromal && kj == Kind::Epithelial)
                    || (ki == Kind::Epithelial && kj == Kind::Stromal)
                {
                    self.edges.push(k as u32);
                }
            }
            self.generation = Some(conn.generation());
            self.kinds.clear();
            self.kinds.extend_from_slice(kinds);
        }
        &self.edges
    }
}

impl Model {
    /// Advances `nsteps` steps. On failure the failing step is undone (earlier steps of this call stay);
    /// the error says which step failed.
    pub fn step(&mut self, nsteps: u64) -> Result<()> {
        for k in 0..nsteps {
            self.step_once().map_err(|e| match e {
                Error::Callback(m) => Error::Callback(format!("step {} of {nsteps}: {m}", k + 1)),
                Error::Numerical(m) => Error::Numerical(format!("step {} of {nsteps}: {m}", k + 1)),
                other => other,
            })?;
        }
        Ok(())
    }

    fn step_once(&mut self) -> Result<()> {
        // Events: decide on the current indices; keep a snapshot only when something will change.
        let t0 = std::time::Instant::now();
        let snapshot = if self.options.turnover.any() {
            self.update_region_states();
            let plan = self.plan_events()?;
            if plan.remove.iter().any(|&r| r)
                || !plan.divisions.is_empty()
                || !plan.onsets.is_empty()
            {
                let snap = (
                    self.tissue.clone(),
                    self.conn.clone(),
                    self.events,
                    self.conn_stale,
                );
                self.apply_events(plan)?;
                Some(snap)
            } else {
                None
            }
        } else {
            None
        };
        let t1 = std::time::Instant::now();
        let (conn0, forces0) = (self.times.connectivity, self.times.forces);
        let result = if self.method == Method::Euler {
            self.move_nodes()
        } else {
            self.move_nodes_method()
        };
        let moved = t1.elapsed().as_secs_f64();
        self.times.events += (t1 - t0).as_secs_f64();
        self.times.integration +=
            moved - (self.times.connectivity - conn0) - (self.times.forces - forces0);
        if let (Err(_), Some((t, c, e, stale))) = (&result, snapshot) {
            self.tissue = t;
            self.conn = c;
            self.events = e;
            self.conn_stale = stale;
        }
        result
    }

    /// Connectivity update, forces, move, boundary conditions, time. Changes nothing unless it succeeds.
    fn move_nodes(&mut self) -> Result<()> {
        // Positions set by epi_tissue_set_positions may lie where no connectivity can be built.
        crate::tissue::check_extent(
            self.tissue.positions(),
            &self.tissue.periodic_box(),
            self.tissue.params().z_gap,
            "positions",
        )?;
        self.update_connectivity()?;
        let n = self.tissue.len();
        let mut f = std::mem::take(&mut self.force_buf);
        f.resize(n, [0.0; 3]);
        let r = self.total_forces(&mut f);
        let r = r.and_then(|_| self.advance_positions(&mut f));
        self.force_buf = f;
        r
    }

    /// Model forces plus user forces into `f`, user forces called at the tissue's time.
    pub(crate) fn total_forces(&mut self, f: &mut [Vec3]) -> Result<()> {
        let time = self.tissue.time();
        self.total_forces_at(f, time)
    }

    /// Model forces plus user forces into `f`, user forces called at `time` (a stage time).
    pub(crate) fn total_forces_at(&mut self, f: &mut [Vec3], time: f64) -> Result<()> {
        let t0 = std::time::Instant::now();
        let r = self.total_forces_untimed(f, time);
        self.times.forces += t0.elapsed().as_secs_f64();
        r
    }

    fn total_forces_untimed(&mut self, f: &mut [Vec3], time: f64) -> Result<()> {
        self.force_evaluations += 1;
        self.forces(f)?;
        if self.user.is_empty() {
            return Ok(());
        }
        let n = f.len();
        let mut buf = std::mem::take(&mut self.user_buf);
        buf.resize(n, [0.0; 3]);
        let mut result = Ok(());
        for (id, force) in self.user.iter_mut() {
            buf.iter_mut().for_each(|v| *v = [0.0; 3]);
            if let Err(m) = force(self.tissue.positions(), self.tissue.kinds(), time, &mut buf) {
                result = Err(Error::Callback(format!("user force {id} failed: {m}")));
                break;
            }
            if let Some(i) = buf.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
                result = Err(Error::Numerical(format!(
                    "user force {id} gave a non-finite force on node {i}"
                )));
                break;
            }
            for (a, b) in f.iter_mut().zip(&buf) {
                for d in 0..3 {
                    a[d] += b[d];
                }
            }
        }
        self.user_buf = buf;
        result
    }

    /// `r <- r + (dt/nu) F` (with the z anchor and pins), then wrap and advance time. The new
    /// positions are written over the forces `f` (a scratch buffer: `model_forces` zeroes it first),
    /// not into a second list (24 bytes per node). On error the tissue is unchanged.
    fn advance_positions(&mut self, f: &mut [Vec3]) -> Result<()> {
        let p = *self.tissue.params();
        let h = p.dt / p.nu;
        let anchor = z_anchor_force(self.options.z_anchor, f, self.tissue.kinds());
        for (v, r) in f.iter_mut().zip(self.tissue.positions()) {
            *v = [r[0] + h * v[0], r[1] + h * v[1], r[2] + h * (v[2] - anchor)];
        }
        methods::check_displacement(self.tissue.positions(), f, self.max_displacement())?;
        self.commit_positions(f)?;
        self.tissue.advance(p.dt, 1);
        Ok(())
    }

    /// `stroma_fixed_z`: every stromal cell's next z set back to its current one; `stroma_fixed`: its
    /// whole position (out of line: only runs with an option take it).
    #[inline(never)]
    fn hold_stroma(&self, next: &mut [Vec3], whole: bool) {
        for ((r, k), now) in next
            .iter_mut()
            .zip(self.tissue.kinds())
            .zip(self.tissue.positions())
        {
            if *k == Kind::Stromal {
                if whole {
                    *r = *now;
                } else {
                    r[2] = now[2];
                }
            }
        }
    }

    /// Pins (the epithelial `pin_height`, the stroma with `stroma_fixed_z`, `stroma_fixed`), the finiteness
    /// check, wrap into the box: then `next` becomes the positions (the connectivity's shifts follow
    /// the wraps). Returns whether a node wrapped. On error nothing changes.
    pub(crate) fn commit_positions(&mut self, next: &mut [Vec3]) -> Result<bool> {
        if let Some(z) = self.options.pin_height {
            for (r, k) in next.iter_mut().zip(self.tissue.kinds()) {
                if *k == Kind::Epithelial {
                    r[2] = z;
                }
            }
        }
        // The parameters `stroma_fixed_z` (stromal cells keep their heights) and `stroma_fixed` (they
        // stay where they are).
        match self.tissue.params().stroma_hold() {
            StromaHold::Free => {}
            hold => self.hold_stroma(next, hold == StromaHold::Whole),
        }
        if let Some(i) = next.iter().position(|r| !r.iter().all(|x| x.is_finite())) {
            return Err(Error::Numerical(format!(
                "the new position of node {i} is not finite"
            )));
        }
        // A move so large (a huge user force) that no connectivity could be built after it.
        let bx = self.tissue.periodic_box();
        let z_gap = self.tissue.params().z_gap;
        if let Err(e) = crate::tissue::check_extent(next, &bx, z_gap, "the new positions") {
            return Err(Error::Numerical(format!("the move is too large: {e}")));
        }
        // Only the nodes that wrap are listed (a few in a step: not a list of 8 bytes per node).
        let mut wraps = Vec::new();
        for (k, r) in next.iter_mut().enumerate() {
            if !bx.contains(*r) {
                let (w, s) = bx.wrap(*r);
                *r = w;
                if s != [0, 0] {
                    wraps.push((k as u32, s));
                }
            }
        }
        let wrapped_any = !wraps.is_empty();
        if wrapped_any {
            self.conn.apply_wraps_of(&wraps);
        }
        self.tissue.positions_mut().copy_from_slice(next);
        Ok(wrapped_any)
    }

    /// Migration scene: epithelial cells in the proliferative region cycle, the others pause.
    fn update_region_states(&mut self) {
        if self.options.turnover.proliferation == Proliferation::Off {
            return;
        }
        let p = *self.tissue.params();
        let x_c = self.tissue.periodic_box().lx / 2.0;
        for i in 0..self.tissue.len() {
            if self.tissue.kinds()[i] != Kind::Epithelial
                || self.tissue.states()[i] == CellState::Apoptotic
            {
                continue;
            }
            let s = match self.options.turnover.proliferation {
                Proliferation::All => CellState::Proliferative,
                _ => match region(
                    self.tissue.positions()[i][0],
                    x_c,
                    p.proliferative_half_width,
                    p.migratory_half_width,
                ) {
                    Region::Proliferative => CellState::Proliferative,
                    _ => CellState::Differentiated,
                },
            };
            if self.tissue.states()[i] != s {
                self.tissue.set_state(i, s);
            }
        }
    }

    /// Decides this step's removals, apoptosis onsets and divisions on the current indices.
    fn plan_events(&mut self) -> Result<Plan> {
        let t = &self.tissue;
        let n = t.len();
        let p = *t.params();
        let turnover = self.options.turnover;
        let mut plan = Plan {
            remove: vec![false; n],
            ..Plan::default()
        };
        let time = t.time();
        // Apoptotic cells at the end of apoptosis.
        for i in 0..n {
            if t.states()[i] == CellState::Apoptotic
                && time - t.apoptosis_start()[i] >= p.apoptosis_duration - 1e-9 * p.dt
            {
                plan.remove[i] = true;
                plan.apoptotic_removals += 1;
            }
        }
        let bx = t.periodic_box();
        let near = |e: &crate::geometry::PeriodicEdge| {
            let a = t.positions()[e.i as usize];
            let b = bx.image(t.positions()[e.j as usize], e.shift);
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() < p.cutoff
        };
        if turnover.anoikis {
            let mut anchored = vec![false; n];
            // Only an epithelial cell's flag is read: only the epithelial-stromal edges are measured.
            let edges = self.conn.edges();
            for &e in self.mixed_edges.of(&self.conn, t.kinds()) {
                let e = &edges[e as usize];
                if near(e) {
                    anchored[e.i as usize] = true;
                    anchored[e.j as usize] = true;
                }
            }
            for (i, &anchored) in anchored.iter().enumerate() {
                if t.kinds()[i] == Kind::Epithelial && !anchored && !plan.remove[i] {
                    plan.remove[i] = true;
                    plan.anoikis += 1;
                }
            }
        }
        if turnover.density_death {
            // The conditions that need no geometry first: most steps have no candidate, and then
            // neither the areas nor the apoptotic neighbours are computed.
            let x_c = bx.lx / 2.0;
            let candidates: Vec<usize> = (0..n)
                .filter(|&i| {
                    t.kinds()[i] == Kind::Epithelial
                        && t.states()[i] != CellState::Apoptotic
                        && !plan.remove[i]
                        && t.ages()[i] > p.min_death_age
                        && region(
                            t.positions()[i][0],
                            x_c,
                            p.proliferative_half_width,
                            p.migratory_half_width,
                        ) == Region::Death
                })
                .collect();
            if !candidates.is_empty() {
                let mut area = vec![0.0; n];
                surface_areas(&self.tissue, &self.conn, &mut area)?;
                let t = &self.tissue;
                let mut apoptotic_neighbour = vec![false; n];
                if t.states().contains(&CellState::Apoptotic) {
                    for e in self.conn.edges() {
                        let (i, j) = (e.i as usize, e.j as usize);
                        if t.states()[j] == CellState::Apoptotic {
                            apoptotic_neighbour[i] = true;
                        }
                        if t.states()[i] == CellState::Apoptotic {
                            apoptotic_neighbour[j] = true;
                        }
                    }
                }
                for i in candidates {
                    if area[i] > 0.0 && area[i] < p.critical_area && !apoptotic_neighbour[i] {
                        plan.onsets.push(i);
                    }
                }
            }
        }
        // Divisions, in index order; each draws its angle and its daughters' cycles, then the renewal victim.
        let dividing: Vec<usize> = (0..n)
            .filter(|&i| {
                let t = &self.tissue;
                t.kinds()[i] == Kind::Epithelial
                    && t.states()[i] == CellState::Proliferative
                    && !plan.remove[i]
                    && t.progress()[i] >= t.cycles()[i]
            })
            .collect();
        if dividing.is_empty() {
            return Ok(plan);
        }
        let mut epithelial_nbrs: Vec<Vec<Vec3>> = vec![Vec::new(); n];
        {
            let t = &self.tissue;
            let is_div: Vec<bool> = (0..n).map(|i| dividing.binary_search(&i).is_ok()).collect();
            for e in self.conn.edges() {
                let (i, j) = (e.i as usize, e.j as usize);
                if t.kinds()[i] != Kind::Epithelial || t.kinds()[j] != Kind::Epithelial || i == j {
                    continue;
                }
                if is_div[i] {
                    epithelial_nbrs[i].push(bx.image(t.positions()[j], e.shift));
                }
                if is_div[j] {
                    let s = [-e.shift[0], -e.shift[1]];
                    epithelial_nbrs[j].push(bx.image(t.positions()[i], s));
                }
            }
        }
        let mut chosen = vec![false; n];
        for &i in &dividing {
            chosen[i] = true;
        }
        for &i in &plan.onsets {
            chosen[i] = true;
        }
        for &i in &dividing {
            let parent = self.tissue.positions()[i];
            let mut pts = vec![parent];
            pts.extend_from_slice(&epithelial_nbrs[i]);
            let basis = division_plane(&pts);
            let state = self.tissue.states()[i];
            let rng = self.tissue.rng_mut();
            let angle = rng.random_range(0.0..std::f64::consts::TAU);
            let (a, b) = daughter_positions(parent, basis, p.division_separation, angle);
            let ca = draw_cycle(rng, &p);
            let cb = draw_cycle(rng, &p);
            plan.divisions.push((
                i,
                Daughter {
                    pos: a,
                    state,
                    cycle: ca,
                },
                Daughter {
                    pos: b,
                    state,
                    cycle: cb,
                },
            ));
            if turnover.renewal && plan.anoikis == 0 {
                let t = &self.tissue;
                let eligible: Vec<usize> = (0..n)
                    .filter(|&j| {
                        t.kinds()[j] == Kind::Epithelial
                            && t.states()[j] != CellState::Apoptotic
                            && !plan.remove[j]
                            && !chosen[j]
                            && t.ages()[j] > p.min_death_age
                    })
                    .collect();
                if !eligible.is_empty() {
                    let k = self.tissue.rng_mut().random_range(0..eligible.len());
                    chosen[eligible[k]] = true;
                    plan.onsets.push(eligible[k]);
                }
            }
        }
        Ok(plan)
    }

    /// Applies a plan: onsets, divisions (daughter a at the parent's index, b appended), removals; then the
    /// connectivity follows them incrementally (`Connectivity::follow_events`), or is marked for rebuild
    /// when that is refused.
    fn apply_events(&mut self, plan: Plan) -> Result<()> {
        for &i in &plan.onsets {
            self.tissue.set_state(i, CellState::Apoptotic);
        }
        self.events.apoptosis_onsets += plan.onsets.len() as u64;
        let n0 = self.tissue.len();
        for (i, a, b) in &plan.divisions {
            self.tissue.divide(*i, *a, *b);
        }
        self.events.divisions += plan.divisions.len() as u64;
        let mut remove = plan.remove;
        remove.resize(self.tissue.len(), false);
        debug_assert!(remove[n0..].iter().all(|r| !r));
        if remove.iter().any(|&r| r) {
            self.tissue.remove_nodes(&remove);
        }
        self.events.apoptotic_removals += plan.apoptotic_removals;
        self.events.anoikis_removals += plan.anoikis;
        if (!plan.divisions.is_empty() || remove.iter().any(|&r| r)) && !self.conn_stale {
            // Incremental insertion and removal; a rebuild only if they refuse the change.
            let parents: Vec<usize> = plan.divisions.iter().map(|d| d.0).collect();
            if self
                .conn
                .follow_events(
                    &parents,
                    &remove,
                    self.tissue.positions(),
                    self.tissue.kinds(),
                )
                .is_err()
            {
                self.conn_stale = true;
            }
        } else if !plan.divisions.is_empty() || remove.iter().any(|&r| r) {
            self.conn_stale = true;
        }
        Ok(())
    }

    pub(crate) fn rebuild(&mut self) -> Result<()> {
        self.remesh()?;
        self.events.rebuilds += 1;
        self.conn_stale = false;
        Ok(())
    }
}

/// The z anchor's force, subtracted from every node's z force: the mean z force on the cells (so their
/// mean z velocity is zero), or 0 when the anchor is off or there are no cells.
pub(crate) fn z_anchor_force(on: bool, f: &[Vec3], kinds: &[Kind]) -> f64 {
    if !on {
        return 0.0;
    }
    let (sum, count) = f
        .iter()
        .zip(kinds)
        .filter(|(_, k)| k.is_cell())
        .fold((0.0, 0usize), |(s, c), (v, _)| (s + v[2], c + 1));
    if count > 0 {
        sum / count as f64
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::file::Scene;
    use crate::scene::run::build_model;

    /// The anoikis test's epithelial-stromal edges, kept per connectivity generation, are at every step
    /// of a renewing tissue (repairs, divisions, deaths, anoikis) those of the current edge list.
    #[test]
    fn the_kept_epithelial_stromal_edges_follow_the_connectivity() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/renewing.toml");
        let scene = Scene::load(std::path::Path::new(path)).unwrap();
        let v = scene.variants.iter().find(|v| v.name == "base").unwrap();
        let mut m = build_model(&scene, v, 2).unwrap();
        let mut generations = std::collections::BTreeSet::new();
        for _ in 0..1500 {
            m.step(1).unwrap();
            let kinds = m.tissue.kinds().to_vec();
            let want: Vec<u32> = m
                .conn
                .edges()
                .iter()
                .enumerate()
                .filter(|(_, e)| {
                    let (a, b) = (kinds[e.i as usize], kinds[e.j as usize]);
                    matches!(
                        (a, b),
                        (Kind::Epithelial, Kind::Stromal) | (Kind::Stromal, Kind::Epithelial)
                    )
                })
                .map(|(k, _)| k as u32)
                .collect();
            let got = m.mixed_edges.of(&m.conn, &kinds).to_vec();
            assert_eq!(got, want, "at t = {}", m.tissue.time());
            generations.insert(m.conn.generation());
        }
        assert!(m.events.anoikis_removals > 0 && m.events.divisions > 0);
        assert!(generations.len() > 100, "{} generations", generations.len());
    }
}
