//! A tissue with its connectivity and force workspace: what a C caller's `epi_tissue` handle holds.
//!
//! The connectivity is built when the model is made (so coincident or degenerate input is refused at
//! creation with `EPI_ERR_GEOMETRY`) and rebuilt by [`Model::remesh`]; forces and energies are evaluated on
//! the current connectivity at the current positions.

use crate::connectivity::Connectivity;
use crate::error::{Error, Result};
use crate::geometry::{PeriodicEdge, PeriodicTriangle, Vec3};
use crate::integrate::{EventCounts, Method, RkWork, StepTimes};
use crate::lifecycle::Turnover;
use crate::mechanics::{model_energies, model_forces, surface_curvature, Energies, Workspace};
use crate::tissue::{Kind, Tissue};

/// A user force: called once per force evaluation with the positions, kinds and time; writes one force per
/// node into the zeroed buffer, which is added to the model forces. An `Err` aborts the step.
pub type UserForce =
    Box<dyn FnMut(&[Vec3], &[Kind], f64, &mut [Vec3]) -> std::result::Result<(), String> + Send>;

/// What a scene switches on beyond the forces (all off by default).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOptions {
    pub turnover: Turnover,
    /// Fixed-geometry comparison: epithelial z is reset to this height after every move.
    pub pin_height: Option<f64>,
    /// Remove the mean z velocity of the cells from every node (the published migration runs' anchor).
    pub z_anchor: bool,
}

/// A tissue and what is derived from it.
pub struct Model {
    pub(crate) tissue: Tissue,
    pub(crate) conn: Connectivity,
    ws: Workspace,
    pub(crate) options: StepOptions,
    pub(crate) user: Vec<(u32, UserForce)>,
    next_force_id: u32,
    pub(crate) events: EventCounts,
    /// The topology changed (division, removal): the connectivity must be rebuilt before the next forces.
    pub(crate) conn_stale: bool,
    pub(crate) force_buf: Vec<Vec3>,
    pub(crate) user_buf: Vec<Vec3>,
    /// The time-stepping method (forward Euler by default); not stored in checkpoints.
    pub(crate) method: Method,
    /// The displacement bound of one (sub-)step; `None`: the spring cutoff. Not stored in checkpoints.
    pub(crate) max_displacement: Option<f64>,
    pub(crate) rk: RkWork,
    /// Force evaluations (model + user forces) made by stepping since creation (work counts).
    pub(crate) force_evaluations: u64,
    /// Wall time of stepping by stage (diagnostics).
    pub(crate) times: StepTimes,
    /// The epithelial-stromal edges of the connectivity (the anoikis test's), kept per generation.
    pub(crate) mixed_edges: crate::integrate::MixedEdges,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("nodes", &self.tissue.len())
            .field("time", &self.tissue.time())
            .field("options", &self.options)
            .field("user_forces", &self.user.len())
            .field("events", &self.events)
            .field("method", &self.method)
            .finish()
    }
}

impl Model {
    /// What the model keeps on the heap, array by array: each array's capacity times its element's
    /// size (see [`crate::memory`]).
    #[doc(hidden)]
    pub fn heap_parts(&self) -> crate::memory::HeapParts {
        let mut p = crate::memory::HeapParts::default();
        p.within("tissue", |p| self.tissue.heap(p));
        p.within("conn", |p| self.conn.heap(p));
        p.within("ws", |p| self.ws.heap(p));
        p.vec("force_buf", &self.force_buf);
        p.vec("user_buf", &self.user_buf);
        p.within("rk", |p| self.rk.heap(p));
        p.within("mixed_edges", |p| self.mixed_edges.heap(p));
        p
    }

    /// Builds the connectivity of `tissue`.
    pub fn new(tissue: Tissue) -> Result<Model> {
        let conn = Self::connect(&tissue)?;
        Ok(Self::new_with(tissue, conn))
    }

    fn new_with(tissue: Tissue, conn: Connectivity) -> Model {
        Model {
            tissue,
            conn,
            ws: Workspace::default(),
            options: StepOptions::default(),
            user: Vec::new(),
            next_force_id: 1,
            events: EventCounts::default(),
            conn_stale: false,
            force_buf: Vec::new(),
            user_buf: Vec::new(),
            method: Method::Euler,
            max_displacement: None,
            rk: RkWork::default(),
            force_evaluations: 0,
            mixed_edges: Default::default(),
            times: StepTimes::default(),
        }
    }

    fn connect(t: &Tissue) -> Result<Connectivity> {
        crate::tissue::check_extent(
            t.positions(),
            &t.periodic_box(),
            t.params().z_gap,
            "positions",
        )?;
        let mut c =
            Connectivity::build(t.positions(), t.kinds(), t.periodic_box(), t.params().z_gap)?;
        Self::surface_option(&mut c, t)?;
        Ok(c)
    }

    /// Switches the connectivity to the option `cell_triangulation` when the tissue's parameters ask.
    fn surface_option(c: &mut Connectivity, t: &Tissue) -> Result<()> {
        if t.params().cell_triangulation != 0.0 {
            c.set_cell_triangulation(true, t.positions(), t.kinds(), t.params().z_gap)?;
        }
        Ok(())
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.tissue.len()
    }

    /// Whether there are no nodes (never, for a built model).
    pub fn is_empty(&self) -> bool {
        self.tissue.is_empty()
    }

    pub fn tissue(&self) -> &Tissue {
        &self.tissue
    }

    pub fn connectivity(&self) -> &Connectivity {
        &self.conn
    }

    /// Switches the connectivity's self-audit on (a fresh record) or off: see
    /// [`Connectivity::set_audit`]. For tests and debugging: it costs a full test of every predicate
    /// and a validation of the triangulation per step.
    pub fn set_connectivity_audit(&mut self, on: bool) {
        self.conn.set_audit(on);
    }

    /// The connectivity's self-audit record ([`Connectivity::audit`]), `None` when it is off.
    pub fn connectivity_audit(&self) -> Option<crate::connectivity::Audit> {
        self.conn.audit()
    }

    /// Moves the nodes (no wrap, no remesh); on error nothing changes.
    pub fn set_positions(&mut self, pos: &[Vec3]) -> Result<()> {
        self.tissue.set_positions(pos)
    }

    /// Rebuilds the connectivity from the current positions; on error the old connectivity stays.
    pub fn remesh(&mut self) -> Result<()> {
        let mut c = Self::connect(&self.tissue)?;
        c.adopt_audit(&self.conn);
        self.conn = c;
        self.conn_stale = false;
        Ok(())
    }

    /// Model forces (user forces excluded) into `out` (one per node); on error `out` is left zeroed or
    /// partial and the model is unchanged.
    pub fn forces(&mut self, out: &mut [Vec3]) -> Result<Energies> {
        model_forces(&self.tissue, &self.conn, &mut self.ws, out)
    }

    /// `U_s` and `U_b` at the current positions.
    pub fn energies(&mut self) -> Result<Energies> {
        model_energies(&self.tissue, &self.conn, &mut self.ws)
    }

    /// `G_j`, `A_j` per node.
    pub fn curvature(&self, g: &mut [f64], area: &mut [f64]) -> Result<()> {
        if g.len() != self.tissue.len() || area.len() != self.tissue.len() {
            return Err(Error::invalid(
                "curvature buffers must have one value per node",
            ));
        }
        surface_curvature(&self.tissue, &self.conn, g, area)
    }

    /// The scene switches.
    pub fn options(&self) -> &StepOptions {
        &self.options
    }

    /// Sets the scene switches. Switching the pin on without a height pins at the mean epithelial height.
    pub fn set_options(&mut self, o: StepOptions) -> Result<()> {
        if let Some(z) = o.pin_height {
            if !z.is_finite() {
                return Err(Error::invalid(format!("pin height {z} is not finite")));
            }
        }
        self.options = o;
        Ok(())
    }

    /// The mean z of the epithelial cells (the fixed-geometry pin height `z_F`).
    pub fn mean_epithelial_height(&self) -> Option<f64> {
        let t = &self.tissue;
        let (s, c) = t
            .positions()
            .iter()
            .zip(t.kinds())
            .filter(|(_, k)| **k == Kind::Epithelial)
            .fold((0.0, 0usize), |(s, c), (p, _)| (s + p[2], c + 1));
        (c > 0).then(|| s / c as f64)
    }

    /// Adds a user force; returns its id.
    pub fn add_force(&mut self, f: UserForce) -> u32 {
        let id = self.next_force_id;
        self.next_force_id += 1;
        self.user.push((id, f));
        id
    }

    /// Removes the user force `id`.
    pub fn remove_force(&mut self, id: u32) -> Result<()> {
        let k = self
            .user
            .iter()
            .position(|(i, _)| *i == id)
            .ok_or_else(|| {
                Error::invalid(format!("`id` = {id} names no user force of this tissue"))
            })?;
        drop(self.user.remove(k));
        Ok(())
    }

    /// The complete state as checkpoint bytes (see `io::checkpoint`), with `user` bytes appended.
    pub fn checkpoint(&self, user: Vec<u8>) -> Vec<u8> {
        let o = &self.options;
        let e = &self.events;
        let extra = crate::io::checkpoint::Extra {
            proliferation: o.turnover.proliferation,
            renewal: o.turnover.renewal,
            anoikis: o.turnover.anoikis,
            density_death: o.turnover.density_death,
            z_anchor: o.z_anchor,
            pin_height: o.pin_height,
            events: [
                e.divisions,
                e.apoptosis_onsets,
                e.apoptotic_removals,
                e.anoikis_removals,
                e.rebuilds,
                e.repairs,
            ],
            lz: self.conn.triangulation().lz(),
            method: self.method,
            max_displacement: self.max_displacement,
            user,
        };
        crate::io::checkpoint::encode(&self.tissue.to_state(), &extra)
    }

    /// A model from checkpoint bytes, and the user bytes stored with it. The connectivity is rebuilt on the
    /// same 3-torus, so stepping continues bit for bit.
    pub fn restore(bytes: &[u8]) -> Result<(Model, Vec<u8>)> {
        let (state, x) = crate::io::checkpoint::decode(bytes)?;
        let tissue = Tissue::from_state(state)?;
        crate::tissue::check_extent(
            tissue.positions(),
            &tissue.periodic_box(),
            tissue.params().z_gap,
            "positions",
        )?;
        let mut conn = Connectivity::build_with_period(
            tissue.positions(),
            tissue.kinds(),
            tissue.periodic_box(),
            tissue.params().z_gap,
            Some(x.lz),
        )?;
        Self::surface_option(&mut conn, &tissue)?;
        let mut m = Model::new_with(tissue, conn);
        m.options = StepOptions {
            turnover: Turnover {
                proliferation: x.proliferation,
                renewal: x.renewal,
                anoikis: x.anoikis,
                density_death: x.density_death,
            },
            pin_height: x.pin_height,
            z_anchor: x.z_anchor,
        };
        let v = x.events;
        m.events = EventCounts {
            divisions: v[0],
            apoptosis_onsets: v[1],
            apoptotic_removals: v[2],
            anoikis_removals: v[3],
            rebuilds: v[4],
            repairs: v[5],
        };
        m.set_method(x.method)?;
        m.set_max_displacement(x.max_displacement)?;
        Ok((m, x.user))
    }

    /// Wall time spent by stepping since this model was made, by stage (see [`StepTimes`]; not stored
    /// in checkpoints, never read by the model: diagnostics for benchmarks).
    pub fn step_times(&self) -> StepTimes {
        self.times
    }

    /// Force evaluations made by stepping since this model was made (not stored in checkpoints): one per
    /// forward Euler step, two per Heun step, four per RK4 step, three per bs32 sub-step tried.
    pub fn force_evaluations(&self) -> u64 {
        self.force_evaluations
    }

    /// Event counts since creation.
    pub fn events(&self) -> EventCounts {
        self.events
    }

    /// The edges (not crossing the z gap), canonical.
    pub fn edges(&self) -> &[PeriodicEdge] {
        self.conn.edges()
    }

    /// The epithelial surface `S^E`.
    pub fn surface(&self) -> &[PeriodicTriangle] {
        self.conn.surface()
    }
}
