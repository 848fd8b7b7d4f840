//! The host-owned mode: a force field for frameworks that own their nodes (Chaste and others).
//!
//! The host keeps the node positions, the cell cycle and the time stepping. Once per step it passes its
//! current nodes — positions, kinds and its own stable `u64` ids, in any order — to
//! [`ForceField::compute`] and receives the model forces of MODEL.md in its own order: on cells
//! `-grad(U_s + U_b)`, on ghosts the ghost springs of all their neighbours (cells feel nothing from ghosts).
//! The energies, `G_j`, `A_j`, the edges and `S^E` of that call can be read afterwards.
//!
//! The connectivity is carried from call to call by id:
//! - the same set of ids (in any order) is a pure move: the positions are reordered into the field's own
//!   node order and the connectivity is brought up to date by [`Connectivity::refresh`] (kept when still
//!   Delaunay, repaired by flips otherwise), exactly as `Model::step` does;
//! - ids the field has not seen are inserted, ids it had that are missing are removed, and an id whose kind
//!   changed is re-inserted: all of these go through [`connect_node_set`], the one place that makes the
//!   connectivity of a new node set.
//!
//! Periodic images: a node is identified between calls by its id, and its displacement since the previous
//! call is taken as the minimum image, so a host may wrap positions into the box (as `epi_tissue_step` does)
//! or leave them unwrapped; a node must move less than half a box length between two calls.
//!
//! Rest lengths are all `rest_length` (1 by default): the host mode carries no sister or apoptosis state.
//! `nu` and `dt` are not read (the host integrates). A failed call changes nothing: the field keeps the
//! nodes and the connectivity of its last successful call.

use std::collections::HashMap;

use crate::connectivity::Connectivity;
use crate::delaunay::UpdateOutcome;
use crate::error::{Error, Result};
use crate::geometry::{PeriodicBox, PeriodicEdge, Shift, Vec3};
use crate::mechanics::{model_forces, surface_curvature, Energies, Workspace};
use crate::params::Params;
use crate::tissue::{check_box, check_positions, Kind, Tissue};

/// The nodes of one call, in the host's order.
#[derive(Clone, Copy, Debug)]
pub struct HostNodes<'a> {
    pub pos: &'a [Vec3],
    pub kinds: &'a [Kind],
    pub ids: &'a [u64],
}

/// What one successful `epi_field_compute` did (read with `epi_field_last_call`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CallReport {
    /// Successful calls so far, this one included.
    pub calls: u64,
    /// Nodes of this call.
    pub nodes: u64,
    /// Ids this call inserted (not in the previous call).
    pub inserted: u64,
    /// Ids this call removed (in the previous call, not in this one).
    pub removed: u64,
    /// Ids present in both calls whose kind changed (re-inserted).
    pub kind_changes: u64,
    /// 1 if this call made its connectivity anew (the first call, a node-set change the incremental
    /// insertion and removal refused, or a move that flips could not repair), else 0.
    pub rebuilt: u64,
    /// 2-3 / 3-2 flips that repaired the connectivity after a pure move (0 when it was kept or rebuilt).
    pub flips: u64,
    /// Zero: room for later fields without changing the struct's size.
    pub reserved: [u64; 8],
}

/// The field's nodes in its own order, their connectivity and where each host index of the last call went.
#[derive(Debug)]
struct State {
    /// The nodes in the field's order (positions in the host's frame of the last call).
    tissue: Tissue,
    conn: Connectivity,
    /// id -> index in the field's order.
    index: HashMap<u64, u32>,
    /// Host ids of the last call, in the host's order.
    host_ids: Vec<u64>,
    /// `order[h]`: field index of host index `h` of the last call.
    order: Vec<u32>,
    energies: Energies,
}

/// The host-owned force field (`epi_field` in the C ABI).
#[derive(Debug)]
pub struct ForceField {
    params: Params,
    bbox: PeriodicBox,
    state: Option<State>,
    report: CallReport,
    ws: Workspace,
    /// Scratch: positions and forces in the field's order.
    pos_buf: Vec<Vec3>,
    force_buf: Vec<Vec3>,
}

/// The connectivity of a new node set (after insertions, removals or kind changes), in the field's order,
/// and whether it was rebuilt from scratch.
///
/// `prev` is the field's previous connectivity and `kept[k]` the previous index of new node `k`
/// (`None` for an inserted node; survivors keep their order, inserted nodes follow). The previous
/// triangulation follows the change incrementally ([`Connectivity::follow_node_set`]: removed nodes'
/// stars retriangulated, new nodes inserted), then the moves ([`Connectivity::refresh`]); it is rebuilt
/// from scratch ([`Connectivity::build`]) only when there is none or the incremental path refuses.
fn connect_node_set(
    prev: Option<&Connectivity>,
    kept: &[Option<u32>],
    pos: &[Vec3],
    kinds: &[Kind],
    bbox: PeriodicBox,
    params: &Params,
) -> Result<(Connectivity, bool)> {
    if let Some(prev) = prev {
        if let Some(c) = follow_node_set(prev, kept, pos, kinds) {
            return Ok((c, false));
        }
    }
    let mut c = Connectivity::build(pos, kinds, bbox, params.z_gap)?;
    if params.cell_triangulation != 0.0 {
        c.set_cell_triangulation(true, pos, kinds, params.z_gap)?;
    }
    Ok((c, true))
}

/// The incremental path of [`connect_node_set`], or `None` when it does not apply or is refused.
fn follow_node_set(
    prev: &Connectivity,
    kept: &[Option<u32>],
    pos: &[Vec3],
    kinds: &[Kind],
) -> Option<Connectivity> {
    let n_old = prev.wrap_shifts().len();
    let survivors: Vec<u32> = kept.iter().flatten().copied().collect();
    let appended = kept.len() - survivors.len();
    // Survivors first, in their old order, then the inserted nodes.
    if kept[..survivors.len()].iter().any(|k| k.is_none())
        || survivors.windows(2).any(|w| w[0] >= w[1])
        || survivors.iter().any(|&k| k as usize >= n_old)
    {
        return None;
    }
    let mut removed = vec![true; n_old];
    for &k in &survivors {
        removed[k as usize] = false;
    }
    removed.resize(n_old + appended, false);
    let mut c = prev.clone();
    c.follow_node_set(&removed, appended, pos, kinds).ok()?;
    c.refresh(pos, kinds).ok()?;
    Some(c)
}

/// A tissue holding `pos` as given (possibly outside the box) with default cell states, so that every
/// rest length is `rest_length`.
fn node_tissue(
    pos: &[Vec3],
    kinds: Vec<Kind>,
    bbox: PeriodicBox,
    params: Params,
) -> Result<Tissue> {
    let wrapped = pos.iter().map(|p| bbox.wrap(*p).0).collect();
    let mut t = Tissue::new(wrapped, kinds, bbox, params, 0)?;
    t.set_positions(pos)?;
    Ok(t)
}

/// The whole-period jump of a node between two calls: `round((new - old) / L)` in x and y.
fn jump(bbox: &PeriodicBox, old: Vec3, new: Vec3) -> Shift {
    [
        ((new[0] - old[0]) / bbox.lx).round() as i32,
        ((new[1] - old[1]) / bbox.ly).round() as i32,
    ]
}

impl ForceField {
    /// A field with these parameters in the periodic box `[0, box_x) x [0, box_y)` (z free), no nodes yet.
    pub fn new(params: Params, box_x: f64, box_y: f64) -> Result<ForceField> {
        params.validate()?;
        let bbox = check_box(box_x, box_y)?;
        Ok(ForceField {
            params,
            bbox,
            state: None,
            report: CallReport::default(),
            ws: Workspace::default(),
            pos_buf: Vec::new(),
            force_buf: Vec::new(),
        })
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    pub fn periodic_box(&self) -> PeriodicBox {
        self.bbox
    }

    /// Nodes of the last successful call (0 before the first).
    pub fn len(&self) -> usize {
        self.state.as_ref().map_or(0, |s| s.order.len())
    }

    /// Whether no call has succeeded yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// What the last successful call did.
    pub fn report(&self) -> CallReport {
        self.report
    }

    /// Checks one call's input: lengths agree, at least one node, coordinates finite, ids distinct.
    fn validate(&self, nodes: &HostNodes) -> Result<()> {
        let n = nodes.ids.len();
        if n == 0 {
            return Err(Error::invalid("`n` = 0: the field needs at least one node"));
        }
        if nodes.pos.len() != n || nodes.kinds.len() != n {
            return Err(Error::invalid(format!(
                "{} positions and {} kinds for {n} ids",
                nodes.pos.len(),
                nodes.kinds.len()
            )));
        }
        check_positions(nodes.pos, &self.bbox, "xyz", false)?;
        if self
            .state
            .as_ref()
            .is_some_and(|s| nodes.ids == &s.host_ids[..])
        {
            return Ok(()); // the ids of the last call, in its order: distinct already
        }
        let mut seen: HashMap<u64, usize> = HashMap::with_capacity(n);
        for (h, &id) in nodes.ids.iter().enumerate() {
            if let Some(first) = seen.insert(id, h) {
                return Err(Error::invalid(format!(
                    "`ids[{h}]` = {id} repeats `ids[{first}]`: node ids must be distinct"
                )));
            }
        }
        Ok(())
    }

    /// The model forces on the host's nodes, in the host's order, into `out` (one per node). Inserts and
    /// removes nodes by id as described in the module documentation. On error nothing changes: the field
    /// keeps the nodes and connectivity of its last successful call, and `out` must be discarded.
    pub fn compute(&mut self, nodes: HostNodes, out: &mut [Vec3]) -> Result<CallReport> {
        self.validate(&nodes)?;
        let n = nodes.ids.len();
        if out.len() != n {
            return Err(Error::invalid(format!(
                "force buffer of {} nodes for {n}",
                out.len()
            )));
        }
        let order = self.same_node_set(&nodes);
        let report = match order {
            Some(order) => self.compute_move(&nodes, order, out)?,
            None => self.compute_new_set(&nodes, out)?,
        };
        self.report = report;
        Ok(report)
    }

    /// If the host passed exactly the ids of the last call with unchanged kinds, the field index of each
    /// host index.
    fn same_node_set(&self, nodes: &HostNodes) -> Option<Vec<u32>> {
        let s = self.state.as_ref()?;
        let n = nodes.ids.len();
        if n != s.order.len() {
            return None;
        }
        let kinds = s.tissue.kinds();
        let order: Vec<u32> = if nodes.ids == &s.host_ids[..] {
            s.order.clone() // the usual case: the host's order did not change
        } else {
            // Distinct ids (validated), as many as before, all known: the same set.
            nodes
                .ids
                .iter()
                .map(|id| s.index.get(id).copied())
                .collect::<Option<_>>()?
        };
        let same_kinds = order
            .iter()
            .zip(nodes.kinds)
            .all(|(&k, kind)| kinds[k as usize] == *kind);
        same_kinds.then_some(order)
    }

    /// A pure move: reorder, follow the wraps, refresh the connectivity, forces. All or nothing.
    fn compute_move(
        &mut self,
        nodes: &HostNodes,
        order: Vec<u32>,
        out: &mut [Vec3],
    ) -> Result<CallReport> {
        let bbox = self.bbox;
        let Some(s) = self.state.as_mut() else {
            return Err(Error::invalid("internal: a move without a previous call"));
        };
        let n = order.len();
        // Positions in the field's order.
        let mut pos = std::mem::take(&mut self.pos_buf);
        pos.clear();
        pos.resize(n, [0.0; 3]);
        for (h, &k) in order.iter().enumerate() {
            pos[k as usize] = nodes.pos[h];
        }
        // Whole-period jumps since the last call (a host that wraps into the box): the connectivity's frame
        // follows them, exactly as after the wrap of a tissue step.
        let removed: Vec<Shift> = s
            .tissue
            .positions()
            .iter()
            .zip(&pos)
            .map(|(&old, &new)| {
                let j = jump(&bbox, old, new);
                [-j[0], -j[1]]
            })
            .collect();
        let wrapped = removed.iter().any(|r| *r != [0, 0]);
        if wrapped {
            s.conn.apply_wraps(&removed);
        }
        let undo_wraps = |c: &mut Connectivity| {
            if wrapped {
                let back: Vec<Shift> = removed.iter().map(|r| [-r[0], -r[1]]).collect();
                c.apply_wraps(&back);
            }
        };
        let old_pos = s.tissue.positions().to_vec();
        let result = (|| -> Result<(Option<Connectivity>, UpdateOutcome, Energies)> {
            s.tissue.set_positions(&pos)?;
            // Refreshed on a copy, so that a failure of the forces can still leave the field as it was.
            let mut c = s.conn.clone();
            let outcome = c.refresh(&pos, s.tissue.kinds())?;
            let candidate = (outcome != UpdateOutcome::Kept).then_some(c);
            let mut f = std::mem::take(&mut self.force_buf);
            f.resize(n, [0.0; 3]);
            let conn = candidate.as_ref().unwrap_or(&s.conn);
            let e = model_forces(&s.tissue, conn, &mut self.ws, &mut f);
            for (h, &k) in order.iter().enumerate() {
                out[h] = f[k as usize];
            }
            self.force_buf = f;
            Ok((candidate, outcome, e?))
        })();
        self.pos_buf = pos;
        match result {
            Ok((candidate, outcome, energies)) => {
                if let Some(c) = candidate {
                    s.conn = c;
                }
                if nodes.ids != &s.host_ids[..] {
                    s.host_ids.clear();
                    s.host_ids.extend_from_slice(nodes.ids);
                    s.order = order;
                }
                s.energies = energies;
                let (rebuilt, flips) = match outcome {
                    UpdateOutcome::Kept => (0, 0),
                    UpdateOutcome::Repaired { flips } => (0, flips as u64),
                    UpdateOutcome::Rebuilt(_) => (1, 0),
                };
                Ok(CallReport {
                    calls: self.report.calls + 1,
                    nodes: n as u64,
                    inserted: 0,
                    removed: 0,
                    kind_changes: 0,
                    rebuilt,
                    flips,
                    reserved: [0; 8],
                })
            }
            Err(e) => {
                // Restore the positions (validated finite before) and the connectivity's frame.
                s.tissue.set_positions(&old_pos)?;
                undo_wraps(&mut s.conn);
                Err(e)
            }
        }
    }

    /// A new node set: survivors keep their relative order, inserted nodes follow in the host's order; the
    /// connectivity comes from [`connect_node_set`]. The state is replaced only on success.
    fn compute_new_set(&mut self, nodes: &HostNodes, out: &mut [Vec3]) -> Result<CallReport> {
        let n = nodes.ids.len();
        let host_index: HashMap<u64, usize> = nodes
            .ids
            .iter()
            .enumerate()
            .map(|(h, &id)| (id, h))
            .collect();
        // The field's new order: `src[k]` is the host index of field node k, `kept[k]` its previous index.
        let mut src: Vec<usize> = Vec::with_capacity(n);
        let mut kept: Vec<Option<u32>> = Vec::with_capacity(n);
        let (mut removed, mut kind_changes) = (0u64, 0u64);
        if let Some(s) = &self.state {
            let old_ids = s.field_ids();
            for (k_old, id) in old_ids.iter().enumerate() {
                match host_index.get(id) {
                    Some(&h) => {
                        if s.tissue.kinds()[k_old] != nodes.kinds[h] {
                            kind_changes += 1;
                        }
                        src.push(h);
                        kept.push(Some(k_old as u32));
                    }
                    None => removed += 1,
                }
            }
        }
        let survivors = src.len();
        let known = |id: &u64| {
            self.state
                .as_ref()
                .is_some_and(|s| s.index.contains_key(id))
        };
        for (h, id) in nodes.ids.iter().enumerate() {
            if !known(id) {
                src.push(h);
                kept.push(None);
            }
        }
        let inserted = (n - survivors) as u64;
        let pos: Vec<Vec3> = src.iter().map(|&h| nodes.pos[h]).collect();
        let kinds: Vec<Kind> = src.iter().map(|&h| nodes.kinds[h]).collect();
        let tissue = node_tissue(&pos, kinds, self.bbox, self.params)?;
        let (conn, rebuilt) = connect_node_set(
            self.state.as_ref().map(|s| &s.conn),
            &kept,
            tissue.positions(),
            tissue.kinds(),
            self.bbox,
            &self.params,
        )?;
        let mut f = vec![[0.0; 3]; n];
        let energies = model_forces(&tissue, &conn, &mut self.ws, &mut f)?;
        let mut order = vec![0u32; n];
        for (k, &h) in src.iter().enumerate() {
            order[h] = k as u32;
            out[h] = f[k];
        }
        let index = src
            .iter()
            .enumerate()
            .map(|(k, &h)| (nodes.ids[h], k as u32))
            .collect();
        self.state = Some(State {
            tissue,
            conn,
            index,
            host_ids: nodes.ids.to_vec(),
            order,
            energies,
        });
        Ok(CallReport {
            calls: self.report.calls + 1,
            nodes: n as u64,
            inserted,
            removed,
            kind_changes,
            rebuilt: rebuilt as u64,
            flips: 0,
            reserved: [0; 8],
        })
    }

    fn state(&self) -> Result<&State> {
        self.state.as_ref().ok_or_else(|| {
            Error::invalid("the field has no nodes yet: call compute (epi_field_compute) first")
        })
    }

    /// `U_s` and `U_b` of the last successful call.
    pub fn energies(&self) -> Result<Energies> {
        Ok(self.state()?.energies)
    }

    /// `G_j` and `A_j` of the last call's nodes, in its host order (0 off `S^E`).
    pub fn curvature(&self, g: &mut [f64], area: &mut [f64]) -> Result<()> {
        let s = self.state()?;
        let n = s.order.len();
        if g.len() != n || area.len() != n {
            return Err(Error::invalid(
                "curvature buffers must have one value per node",
            ));
        }
        let (mut gi, mut ai) = (vec![0.0; n], vec![0.0; n]);
        surface_curvature(&s.tissue, &s.conn, &mut gi, &mut ai)?;
        for (h, &k) in s.order.iter().enumerate() {
            g[h] = gi[k as usize];
            area[h] = ai[k as usize];
        }
        Ok(())
    }

    /// The edges of the last call as host-index pairs with the image shift of the second node (edge joins
    /// `r_i` to `r_j + shift . L`), canonical (`i < j`, or `i == j` with a positive shift) and sorted.
    pub fn edges(&self) -> Result<Vec<PeriodicEdge>> {
        let s = self.state()?;
        let host = s.host_of_field();
        let mut e: Vec<PeriodicEdge> = s
            .conn
            .edges()
            .iter()
            .map(|e| {
                let (i, j) = (host[e.i as usize], host[e.j as usize]);
                if i < j || (i == j && e.shift > [0, 0]) {
                    PeriodicEdge {
                        i,
                        j,
                        shift: e.shift,
                    }
                } else {
                    PeriodicEdge {
                        i: j,
                        j: i,
                        shift: [-e.shift[0], -e.shift[1]],
                    }
                }
            })
            .collect();
        e.sort();
        Ok(e)
    }

    /// The triangles of `S^E` of the last call as host-index triples, oriented away from the stroma.
    pub fn surface(&self) -> Result<Vec<[u32; 3]>> {
        let s = self.state()?;
        let host = s.host_of_field();
        Ok(s.conn
            .surface()
            .iter()
            .map(|t| t.v.map(|k| host[k as usize]))
            .collect())
    }
}

impl State {
    /// `host[k]`: host index (last call) of field node `k`.
    fn host_of_field(&self) -> Vec<u32> {
        let mut host = vec![0u32; self.order.len()];
        for (h, &k) in self.order.iter().enumerate() {
            host[k as usize] = h as u32;
        }
        host
    }

    /// The host ids of the last call in the field's order.
    fn field_ids(&self) -> Vec<u64> {
        let mut ids = vec![0u64; self.order.len()];
        for (h, &k) in self.order.iter().enumerate() {
            ids[k as usize] = self.host_ids[h];
        }
        ids
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;
    use crate::scene::lattice::{new_lattice, LatticeSize};

    fn relaxation_tissue(seed: u64) -> Tissue {
        let s = LatticeSize {
            nx: 8,
            ny: 10,
            nz: 2,
            ng: 1,
        };
        new_lattice(s, [0.25; 3], Params::default(), seed).unwrap()
    }

    fn field_for(t: &Tissue) -> ForceField {
        let b = t.periodic_box();
        ForceField::new(*t.params(), b.lx, b.ly).unwrap()
    }

    fn compute(f: &mut ForceField, pos: &[Vec3], kinds: &[Kind], ids: &[u64]) -> Result<Vec<Vec3>> {
        let mut out = vec![[f64::NAN; 3]; ids.len()];
        f.compute(HostNodes { pos, kinds, ids }, &mut out)?;
        Ok(out)
    }

    /// The host's forward Euler step, as `Model::step` does it: `r + (dt/nu) F`, then wrap into the box.
    fn euler(bbox: &PeriodicBox, p: &Params, pos: &mut [Vec3], f: &[Vec3], wrap: bool) {
        let h = p.dt / p.nu;
        for (r, v) in pos.iter_mut().zip(f) {
            let next = [r[0] + h * v[0], r[1] + h * v[1], r[2] + h * v[2]];
            *r = if wrap { bbox.wrap(next).0 } else { next };
        }
    }

    #[test]
    fn first_call_gives_the_model_forces_of_the_same_tissue() {
        let t = relaxation_tissue(3);
        let mut m = Model::new(t.clone()).unwrap();
        let mut want = vec![[0.0; 3]; t.len()];
        let e = m.forces(&mut want).unwrap();
        let mut field = field_for(&t);
        assert!(field.is_empty());
        let got = compute(&mut field, t.positions(), t.kinds(), t.ids()).unwrap();
        assert_eq!(got, want);
        assert_eq!(field.energies().unwrap(), e);
        assert!(e.bending > 0.0 && e.spring > 0.0);
        let r = field.report();
        assert_eq!(
            (r.calls, r.nodes, r.inserted, r.removed, r.rebuilt),
            (1, 320, 320, 0, 1)
        );
        assert_eq!(field.edges().unwrap(), m.edges());
        let s: Vec<[u32; 3]> = m.surface().iter().map(|t| t.v).collect();
        assert_eq!(field.surface().unwrap(), s);
        let (mut g, mut a) = (vec![0.0; 320], vec![0.0; 320]);
        let (mut g2, mut a2) = (vec![0.0; 320], vec![0.0; 320]);
        field.curvature(&mut g, &mut a).unwrap();
        m.curvature(&mut g2, &mut a2).unwrap();
        assert_eq!((g, a), (g2, a2));
    }

    #[test]
    fn host_euler_loop_reproduces_model_step_bit_for_bit() {
        let t = relaxation_tissue(5);
        let (bbox, p) = (t.periodic_box(), *t.params());
        let mut m = Model::new(t.clone()).unwrap();
        let mut field = field_for(&t);
        let mut pos = t.positions().to_vec();
        let (mut flips, mut wraps) = (0, 0);
        for _ in 0..60 {
            let f = compute(&mut field, &pos, t.kinds(), t.ids()).unwrap();
            flips += field.report().flips;
            let before = pos.clone();
            euler(&bbox, &p, &mut pos, &f, true);
            wraps += before
                .iter()
                .zip(&pos)
                .filter(|(a, b)| jump(&bbox, **a, **b) != [0, 0])
                .count();
            m.step(1).unwrap();
            assert_eq!(pos, m.tissue().positions());
        }
        // The run exercised both the flip repair and the wrap bookkeeping.
        assert!(flips > 0 && wraps > 0, "flips {flips} wraps {wraps}");
        assert_eq!(field.report().calls, 60);
    }

    #[test]
    fn host_order_does_not_change_the_forces() {
        let t = relaxation_tissue(7);
        let (bbox, p) = (t.periodic_box(), *t.params());
        let n = t.len();
        let mut a = field_for(&t); // in the tissue's order
        let mut b = field_for(&t); // a different order every call, other ids
        let mut pos = t.positions().to_vec();
        let ids_b: Vec<u64> = t.ids().iter().map(|i| 1000 + 7 * i).collect();
        for step in 0..40usize {
            let fa = compute(&mut a, &pos, t.kinds(), t.ids()).unwrap();
            // Host order: the tissue's at the first call (which fixes the field's order, hence the order in
            // which forces are summed), then a reversal and rotation that changes from call to call.
            let perm: Vec<usize> = if step == 0 {
                (0..n).collect()
            } else {
                (0..n).map(|h| (n - 1 - h + step * 13) % n).collect()
            };
            let pb: Vec<Vec3> = perm.iter().map(|&k| pos[k]).collect();
            let kb: Vec<Kind> = perm.iter().map(|&k| t.kinds()[k]).collect();
            let ib: Vec<u64> = perm.iter().map(|&k| ids_b[k]).collect();
            let fb = compute(&mut b, &pb, &kb, &ib).unwrap();
            let r = b.report();
            if step > 0 {
                assert_eq!((r.inserted, r.removed, r.rebuilt), (0, 0, 0), "a pure move");
            }
            // The field keeps its order: the forces are the same numbers, bit for bit.
            for (h, &k) in perm.iter().enumerate() {
                assert_eq!(fb[h], fa[k], "step {step} node {k}");
            }
            // Same edges, named by node, and the same S^E.
            let name = |ids: &[u64], e: &PeriodicEdge| {
                let (x, y) = (ids[e.i as usize], ids[e.j as usize]);
                (x.min(y), x.max(y))
            };
            let mut ea: Vec<_> = a.edges().unwrap().iter().map(|e| name(&ids_b, e)).collect();
            let mut eb: Vec<_> = b.edges().unwrap().iter().map(|e| name(&ib, e)).collect();
            ea.sort();
            eb.sort();
            assert_eq!(ea, eb);
            let tri = |ids: &[u64], t: &[u32; 3]| t.map(|k| ids[k as usize]);
            let sa: Vec<_> = a
                .surface()
                .unwrap()
                .iter()
                .map(|t| tri(&ids_b, t))
                .collect();
            let sb: Vec<_> = b.surface().unwrap().iter().map(|t| tri(&ib, t)).collect();
            assert_eq!(sa, sb);
            assert_eq!(a.energies().unwrap(), b.energies().unwrap());
            euler(&bbox, &p, &mut pos, &fa, true);
        }
    }

    #[test]
    fn a_host_that_never_wraps_follows_the_same_trajectory() {
        let t = relaxation_tissue(9);
        let (bbox, p) = (t.periodic_box(), *t.params());
        let mut a = field_for(&t);
        let mut b = field_for(&t);
        let (mut pa, mut pb) = (t.positions().to_vec(), t.positions().to_vec());
        let (mut worst_f, mut scale): (f64, f64) = (0.0, 0.0);
        for _ in 0..40 {
            let fa = compute(&mut a, &pa, t.kinds(), t.ids()).unwrap();
            let fb = compute(&mut b, &pb, t.kinds(), t.ids()).unwrap();
            for (x, y) in fa.iter().zip(&fb) {
                for d in 0..3 {
                    worst_f = worst_f.max((x[d] - y[d]).abs());
                    scale = scale.max(x[d].abs());
                }
            }
            euler(&bbox, &p, &mut pa, &fa, true);
            euler(&bbox, &p, &mut pb, &fb, false);
        }
        let outside = pb.iter().filter(|r| !bbox.contains(**r)).count();
        assert!(outside > 0, "the unwrapped host left the box");
        // Positions agree modulo whole periods; the coordinates differ by periods, so only to rounding.
        let worst_x = pa
            .iter()
            .zip(&pb)
            .map(|(x, y)| {
                let d = bbox.min_image(*x, *y);
                d.iter().fold(0.0f64, |m, v| m.max(v.abs()))
            })
            .fold(0.0, f64::max);
        assert!(worst_x < 1e-12, "{worst_x}");
        assert!(worst_f <= 1e-12 * scale, "{worst_f} of {scale}");
    }

    /// The field's forces and everything it reports, for comparing two fields.
    fn snapshot(f: &ForceField) -> (CallReport, Energies, Vec<PeriodicEdge>, Vec<[u32; 3]>) {
        (
            f.report(),
            f.energies().unwrap(),
            f.edges().unwrap(),
            f.surface().unwrap(),
        )
    }

    #[test]
    fn divisions_and_deaths_insert_and_remove_nodes_by_id() {
        let t = relaxation_tissue(11);
        let (bbox, p) = (t.periodic_box(), *t.params());
        let mut field = field_for(&t);
        compute(&mut field, t.positions(), t.kinds(), t.ids()).unwrap();
        // The host: cell 200 divides into new ids 900 and 901, cell 210 dies; ids 0..320 otherwise.
        let (parent, dead) = (200usize, 210usize);
        assert_eq!(t.kinds()[parent], Kind::Epithelial);
        assert_eq!(t.kinds()[dead], Kind::Epithelial);
        let mut ids: Vec<u64> = Vec::new();
        let mut pos: Vec<Vec3> = Vec::new();
        let mut kinds: Vec<Kind> = Vec::new();
        for i in (0..t.len()).rev() {
            // (the host lists its nodes backwards, to show that its order is free)
            if i == dead {
                continue;
            }
            if i == parent {
                let r = t.positions()[i];
                for (id, dx) in [(900, -0.05), (901, 0.05)] {
                    ids.push(id);
                    pos.push(bbox.wrap([r[0] + dx, r[1], r[2]]).0);
                    kinds.push(Kind::Epithelial);
                }
                continue;
            }
            ids.push(i as u64);
            pos.push(t.positions()[i]);
            kinds.push(t.kinds()[i]);
        }
        let got = compute(&mut field, &pos, &kinds, &ids).unwrap();
        let r = field.report();
        // Followed incrementally (the stars of the two removed nodes retriangulated, two nodes inserted),
        // not rebuilt.
        assert_eq!((r.nodes, r.inserted, r.removed, r.rebuilt), (320, 2, 2, 0));
        assert_eq!(field.len(), 320);
        // The field's order: survivors in their old order (0..320 without 200 and 210), then 900 and 901
        // in the host's order. A tissue built from that node set in that order has the same forces.
        let mut order: Vec<u64> = (0..320u64).filter(|&i| i != 200 && i != 210).collect();
        order.extend([900, 901]);
        let at = |id: u64| ids.iter().position(|&x| x == id).unwrap();
        let ref_pos: Vec<Vec3> = order.iter().map(|&id| pos[at(id)]).collect();
        let ref_kinds: Vec<Kind> = order.iter().map(|&id| kinds[at(id)]).collect();
        let reference = Tissue::new(ref_pos, ref_kinds, bbox, p, 0).unwrap();
        let mut m = Model::new(reference).unwrap();
        let mut want = vec![[0.0; 3]; 320];
        m.forces(&mut want).unwrap();
        for (k, &id) in order.iter().enumerate() {
            assert_eq!(got[at(id)], want[k], "node id {id}");
        }
        // Then pure moves, refreshed by flips, follow the reference model's own steps bit for bit.
        let mut f = got;
        for _ in 0..20 {
            euler(&bbox, &p, &mut pos, &f, true);
            m.step(1).unwrap();
            f = compute(&mut field, &pos, &kinds, &ids).unwrap();
            assert_eq!(field.report().rebuilt, 0);
            for (k, &id) in order.iter().enumerate() {
                assert_eq!(pos[at(id)], m.tissue().positions()[k], "node id {id}");
            }
        }
        // A kind change keeps the triangulation (kinds do not enter it): S^E is extracted again, nothing
        // is rebuilt.
        let mut kinds2 = kinds.clone();
        let k = at(17);
        assert_eq!(kinds2[k], Kind::Ghost);
        kinds2[k] = Kind::Stromal;
        compute(&mut field, &pos, &kinds2, &ids).unwrap();
        let r = field.report();
        assert_eq!(
            (r.inserted, r.removed, r.kind_changes, r.rebuilt),
            (0, 0, 1, 0)
        );
    }

    #[test]
    fn refused_calls_change_nothing() {
        let t = relaxation_tissue(13);
        let (bbox, p) = (t.periodic_box(), *t.params());
        let n = t.len();
        let mut field = field_for(&t);
        let mut twin = field_for(&t);
        let f0 = compute(&mut field, t.positions(), t.kinds(), t.ids()).unwrap();
        compute(&mut twin, t.positions(), t.kinds(), t.ids()).unwrap();
        let mut pos = t.positions().to_vec();
        euler(&bbox, &p, &mut pos, &f0, true);
        let (kinds, ids) = (t.kinds(), t.ids());
        let msg = |r: Result<Vec<Vec3>>| r.unwrap_err().to_string();
        let mut dup = ids.to_vec();
        dup[5] = ids[2];
        let e = msg(compute(&mut field, &pos, kinds, &dup));
        assert!(e.contains("`ids[5]` = 2 repeats `ids[2]`"), "{e}");
        let mut nan = pos.clone();
        nan[4][1] = f64::NAN;
        let e = msg(compute(&mut field, &nan, kinds, ids));
        assert!(e.contains("`xyz[13]` (node 4, y) = NaN"), "{e}");
        let e = msg(compute(&mut field, &pos[..n - 1], kinds, ids));
        assert!(e.contains("319 positions and 320 kinds for 320 ids"), "{e}");
        let e = msg(compute(&mut field, &[], &[], &[]));
        assert!(e.contains("`n` = 0"), "{e}");
        let mut short = vec![[0.0; 3]; n - 1];
        let e = field
            .compute(
                HostNodes {
                    pos: &pos,
                    kinds,
                    ids,
                },
                &mut short,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("force buffer of 319 nodes for 320"), "{e}");
        // A failure after the input was accepted: node 1 moved onto node 0 (no valid connectivity), while
        // node 2 jumps by a whole period (the wrap bookkeeping is undone too).
        let mut bad = pos.clone();
        bad[1] = bad[0];
        bad[2][0] += bbox.lx;
        let r = compute(&mut field, &bad, kinds, ids);
        assert!(
            matches!(&r, Err(Error::Geometry(m)) if m.contains("coincide")),
            "{r:?}"
        );
        // The same for a new node set that cannot be triangulated.
        let mut bad_ids = ids.to_vec();
        bad_ids[3] = 5000;
        let r = compute(&mut field, &bad, kinds, &bad_ids);
        assert!(
            matches!(&r, Err(Error::Geometry(m)) if m.contains("coincide")),
            "{r:?}"
        );
        assert_eq!(snapshot(&field), snapshot(&twin));
        // The field continues exactly as its twin that never saw the refused calls.
        for _ in 0..5 {
            let fa = compute(&mut field, &pos, kinds, ids).unwrap();
            let fb = compute(&mut twin, &pos, kinds, ids).unwrap();
            assert_eq!(fa, fb);
            assert_eq!(snapshot(&field), snapshot(&twin));
            euler(&bbox, &p, &mut pos, &fa, true);
        }
        assert_eq!(field.report().calls, 6);
    }

    #[test]
    fn queries_before_the_first_call_are_refused() {
        let f = ForceField::new(Params::default(), 8.0, 8.0).unwrap();
        let e = f.energies().unwrap_err().to_string();
        assert!(e.contains("no nodes yet"), "{e}");
        assert!(f.edges().is_err() && f.surface().is_err());
        let e = ForceField::new(Params::default(), f64::NAN, 8.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("box_x"), "{e}");
    }
}
