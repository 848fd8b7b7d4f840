//! The model forces of a tissue: assembles the pure kernels of `forces` from the tissue's state.
//!
//! `F = -grad(U_s + U_b)` on cells, where `U_s` sums the cell-cell springs shorter than the cutoff and
//! `U_b = sum_j beta |G_j|^alpha` runs over the epithelial surface `S^E`; ghosts feel the ghost springs of
//! all their neighbours and exert nothing. Only what is switched on runs: with `beta = 0` the surface is not
//! visited, and a tissue without ghosts has no ghost edges to loop over.

use crate::connectivity::Connectivity;
use crate::error::{Error, Result};
use crate::forces::bending::{
    bending_energy_masked, bending_forces_masked, curvature, open_star_vertices, vertex_areas,
    BendingForm, BendingLaw, BendingParams,
};
use crate::forces::rest_length::{rest_length, EndState, RestLengthParams};
use crate::forces::spring::{spring_energy, SpringParams};
use crate::forces::spring_plan::{RestLengths, SpringPlan};
use crate::forces::{ForceError, KindCode, NodeKind};
use crate::geometry::{PeriodicBox, Vec3};
use crate::params::Params;
use crate::tissue::{CellState, Kind, Tissue};

impl KindCode for Kind {
    #[inline]
    fn code(self) -> i64 {
        self as i64
    }
}

/// The two model energies.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energies {
    /// `U_s`: cell-cell springs.
    pub spring: f64,
    /// `U_b`: bending.
    pub bending: f64,
}

/// Scratch buffers of a force evaluation, kept by the tissue so that the step loop does not allocate.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    pub rest: Vec<f64>,
    pub g: Vec<f64>,
    pub area: Vec<f64>,
    pub coef: Vec<[f64; 2]>,
    /// The springs of the connectivity `generation` with the node kinds `kinds`, once validated and
    /// sorted (made again when either, or the spring parameters, change).
    springs: Option<SpringCache>,
    /// With `bending_closed_stars`: the vertices with an open star in the surface of the connectivity
    /// `generation` (see [`open_star_vertices`]), and the scratch that finds them.
    open: Option<(u64, Vec<bool>)>,
    open_keys: Vec<(u32, u32, [i32; 2])>,
}

#[derive(Clone, Debug)]
struct SpringCache {
    generation: u64,
    kinds: Vec<Kind>,
    plan: SpringPlan,
}

impl Workspace {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("rest", &self.rest);
        p.vec("g", &self.g);
        p.vec("area", &self.area);
        p.vec("coef", &self.coef);
        if let Some(c) = &self.springs {
            p.vec("springs.kinds", &c.kinds);
            p.within("springs.plan", |p| c.plan.heap(p));
        }
        if let Some((_, o)) = &self.open {
            p.vec("open", o);
        }
        p.vec("open_keys", &self.open_keys);
    }

    /// Sizes the buffers for the tissue and fills the rest lengths of its edges.
    fn prepare(&mut self, t: &Tissue, conn: &Connectivity) {
        let n = t.len();
        self.g.resize(n, 0.0);
        self.area.resize(n, 0.0);
        self.coef.resize(n, [0.0; 2]);
        fill_rest_lengths(t, conn, &mut self.rest);
    }
}

/// The spring plan of the tissue's kinds and the connectivity's edges, made again only when they or
/// the parameters changed.
fn spring_plan<'a>(
    cache: &'a mut Option<SpringCache>,
    t: &Tissue,
    conn: &Connectivity,
) -> Result<&'a mut SpringPlan> {
    let sp = spring_params(t.params());
    let valid = cache.as_ref().is_some_and(|c| {
        c.generation == conn.generation() && c.kinds == t.kinds() && *c.plan.params() == sp
    });
    if !valid {
        // Made again in the old plan's buffers when there is one.
        match cache.take() {
            Some(mut c) => {
                c.plan
                    .remake(t.kinds(), conn.edges(), &sp)
                    .map_err(force_error)?;
                c.generation = conn.generation();
                c.kinds.clear();
                c.kinds.extend_from_slice(t.kinds());
                *cache = Some(c);
            }
            None => {
                let plan = SpringPlan::new(t.kinds(), conn.edges(), &sp).map_err(force_error)?;
                *cache = Some(SpringCache {
                    generation: conn.generation(),
                    kinds: t.kinds().to_vec(),
                    plan,
                });
            }
        }
    }
    Ok(&mut cache.as_mut().expect("made above").plan)
}

/// With the option `bending_closed_stars`, brings `ws.open` up to date: the vertices the bending
/// potential leaves out (those with an open star in the connectivity's surface), found again only when
/// the surface changed. Returns whether the option is on (without it nothing is computed).
fn refresh_skipped(ws: &mut Workspace, t: &Tissue, conn: &Connectivity) -> Result<bool> {
    if t.params().bending_closed_stars == 0.0 {
        return Ok(false);
    }
    let n = t.len();
    let valid = ws
        .open
        .as_ref()
        .is_some_and(|(g, o)| *g == conn.generation() && o.len() == n);
    if !valid {
        let mut o = ws.open.take().map(|(_, o)| o).unwrap_or_default();
        open_star_vertices(n, conn.surface(), &mut ws.open_keys, &mut o).map_err(force_error)?;
        ws.open = Some((conn.generation(), o));
    }
    Ok(true)
}

/// Whether the bending term runs: `beta != 0` and a surface to act on (else it costs nothing).
fn bending_on(t: &Tissue, conn: &Connectivity) -> bool {
    t.params().beta != 0.0 && !conn.surface().is_empty()
}

/// Spring parameters from the model parameters.
pub fn spring_params(p: &Params) -> SpringParams {
    SpringParams {
        k: p.k,
        p_same: p.p_same,
        p_diff: p.p_diff,
        cutoff: p.cutoff,
        k_ghost: p.k_ghost,
    }
}

/// Bending parameters from the model parameters: the paper's power law `|G|^alpha`, or the smoothed
/// bending potential `(G^2 + delta^2)^(alpha/2)` when `bending_delta = delta > 0`; the exact force
/// `-grad U_b`, or the supplement's formula when `bending_supplement = 1`.
pub fn bending_params(p: &Params) -> BendingParams {
    BendingParams {
        beta: p.beta,
        alpha: p.alpha,
        law: if p.bending_delta > 0.0 {
            BendingLaw::Smoothed {
                delta: p.bending_delta,
            }
        } else {
            BendingLaw::Power
        },
        form: if p.bending_supplement != 0.0 {
            BendingForm::Supplement
        } else {
            BendingForm::Exact
        },
    }
}

/// Maps a kernel error to the engine's error.
pub fn force_error(e: ForceError) -> Error {
    match e {
        ForceError::DegenerateTriangle { .. } | ForceError::ZeroLengthEdge { .. } => {
            Error::Geometry(format!("{e}: move the nodes apart or remesh"))
        }
        ForceError::NonFiniteEdge { .. } | ForceError::NonFiniteCurvature { .. } | ForceError::NonFiniteForce { .. } => {
            Error::Numerical(e.to_string())
        }
        ForceError::InvalidParameter { name } => Error::invalid(format!(
            "parameter `{name}` is outside the domain the force law accepts (the power law needs `alpha` >= 1)"
        )),
        _ => Error::invalid(e.to_string()),
    }
}

fn end_state(t: &Tissue, i: usize) -> EndState {
    let kind = match t.kinds()[i] {
        Kind::Ghost => NodeKind::Ghost,
        Kind::Stromal => NodeKind::Stromal,
        Kind::Epithelial => NodeKind::Epithelial,
    };
    match t.states()[i] {
        CellState::Apoptotic => EndState {
            kind,
            apoptosis_time: Some(t.time() - t.apoptosis_start()[i]),
        },
        _ => EndState::healthy(kind),
    }
}

/// Rest length of every edge from the tissue's cell states (MODEL.md rules; see `forces::rest_length`).
pub fn fill_rest_lengths(t: &Tissue, conn: &Connectivity, rest: &mut Vec<f64>) {
    let p = t.params();
    let rp = RestLengthParams {
        t_grow: p.growth_time,
        division_separation: p.division_separation,
    };
    rest.clear();
    if !t.has_special_rest_lengths() {
        rest.resize(conn.edges().len(), p.rest_length);
        return;
    }
    let (ids, sisters, ages) = (t.ids(), t.sisters(), t.ages());
    // The rule runs for the edges at a node where it can differ (`has_special_rest_length`); the
    // others keep `rest_length`, which is what the rule gives them (`rest_length * 1`).
    // Filled with `rest_length`, then the rule at the few edges with a special end (a fill and a
    // test per edge: the per-edge closure of a `collect` was ~27 instructions an edge, every step of
    // the turnover scenes).
    let special: Vec<bool> = (0..t.len()).map(|i| t.has_special_rest_length(i)).collect();
    rest.resize(conn.edges().len(), p.rest_length);
    for (s, e) in rest.iter_mut().zip(conn.edges()) {
        let (i, j) = (e.i as usize, e.j as usize);
        if special[i] || special[j] {
            let sister_age = (sisters[i] == ids[j] && sisters[j] == ids[i]).then(|| ages[i]);
            *s = p.rest_length * rest_length(end_state(t, i), end_state(t, j), sister_age, &rp);
        }
    }
}

/// Adds the model forces at the tissue's current positions into `out` (zeroed first) and returns the
/// energies. On error `out` must be discarded; nothing else changes.
pub fn model_forces(
    t: &Tissue,
    conn: &Connectivity,
    ws: &mut Workspace,
    out: &mut [Vec3],
) -> Result<Energies> {
    let n = t.len();
    if out.len() != n {
        return Err(Error::invalid(format!(
            "force buffer of {} nodes for {n}",
            out.len()
        )));
    }
    ws.g.resize(n, 0.0);
    ws.area.resize(n, 0.0);
    ws.coef.resize(n, [0.0; 2]);
    out.iter_mut().for_each(|f| *f = [0.0; 3]);
    let p = t.params();
    let bx: PeriodicBox = t.periodic_box();
    // Rest lengths per edge only when some differ from `rest_length` (sisters growing, apoptosis).
    let special = t.has_special_rest_lengths();
    if special {
        fill_rest_lengths(t, conn, &mut ws.rest);
    }
    let plan = spring_plan(&mut ws.springs, t, conn)?;
    let rest = if special {
        RestLengths::PerEdge(&ws.rest)
    } else {
        RestLengths::Uniform(p.rest_length)
    };
    let spring = plan
        .forces(t.positions(), &bx, conn.edges(), rest, out)
        .map_err(force_error)?;
    let bending = if bending_on(t, conn) {
        let on = refresh_skipped(ws, t, conn)?;
        let skip = ws.open.as_ref().filter(|_| on).map(|(_, o)| o.as_slice());
        bending_forces_masked(
            t.positions(),
            &bx,
            conn.surface(),
            &bending_params(p),
            skip,
            &mut ws.g,
            &mut ws.area,
            &mut ws.coef,
            out,
        )
        .map_err(force_error)?
    } else {
        0.0
    };
    if let Some(i) = out.iter().position(|f| !f.iter().all(|v| v.is_finite())) {
        return Err(Error::Numerical(format!(
            "the model force on node {i} is not finite"
        )));
    }
    Ok(Energies { spring, bending })
}

/// The energies at the current positions.
pub fn model_energies(t: &Tissue, conn: &Connectivity, ws: &mut Workspace) -> Result<Energies> {
    ws.prepare(t, conn);
    let p = t.params();
    let bx = t.periodic_box();
    let spring = spring_energy(
        t.positions(),
        &bx,
        t.kinds(),
        conn.edges(),
        &ws.rest,
        &spring_params(p),
    )
    .map_err(force_error)?;
    let bending = if bending_on(t, conn) {
        let on = refresh_skipped(ws, t, conn)?;
        let skip = ws.open.as_ref().filter(|_| on).map(|(_, o)| o.as_slice());
        bending_energy_masked(
            t.positions(),
            &bx,
            conn.surface(),
            &bending_params(p),
            skip,
            &mut ws.g,
            &mut ws.area,
        )
        .map_err(force_error)?
    } else {
        0.0
    };
    Ok(Energies { spring, bending })
}

/// `A_j` of every node on the connectivity's epithelial surface (0 elsewhere), as [`surface_curvature`]
/// leaves it, without the angles.
pub fn surface_areas(t: &Tissue, conn: &Connectivity, area: &mut [f64]) -> Result<()> {
    vertex_areas(t.positions(), &t.periodic_box(), conn.surface(), area).map_err(force_error)
}

/// `G_j` and `A_j` per node (0 off the surface).
pub fn surface_curvature(
    t: &Tissue,
    conn: &Connectivity,
    g: &mut [f64],
    area: &mut [f64],
) -> Result<()> {
    curvature(t.positions(), &t.periodic_box(), conn.surface(), g, area).map_err(force_error)
}
