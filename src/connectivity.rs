//! Tissue-level connectivity: the periodic Delaunay triangulation of all nodes (cells and ghosts), and
//! what the physics reads from it — the xy-periodic edges and the epithelial surface `S^E`.
//!
//! `S^E` (MODEL.md): the triangles of the tetrahedralisation whose three vertices are epithelial and which
//! are a face of at least one tetrahedron whose fourth vertex is stromal, each triangle once.
//!
//! The triangulation is built on positions wrapped into the box; the tissue's stored positions may lie
//! outside it (`epi_tissue_set_positions` does not wrap). Every edge and triangle here is expressed in the
//! frame of the *stored* positions: if node `k` is stored at `wrapped_k + s_k . L`, an edge `(i, j, shift)`
//! of the wrapped triangulation becomes `(i, j, shift - s_j + s_i)`. Energies are then smooth functions of
//! the stored positions for as long as the connectivity is kept.

use crate::delaunay::certificate::{unselected, Sink, MAX_SELECTABLE};
use crate::delaunay::predicates::{moved_image, Frame};
use crate::delaunay::{
    Certificate, DelaunayError, Image, Options, PeriodicDelaunay, Scan, Tol, UpdateOutcome, FACE,
};
use crate::error::{Error, Result};
use crate::geometry::{PeriodicBox, PeriodicEdge, PeriodicTriangle, Shift, Vec3};
use crate::tissue::Kind;
use std::borrow::Cow;

/// The connectivity of a tissue at the positions it was built from.
#[derive(Clone, Debug)]
pub struct Connectivity {
    tri: PeriodicDelaunay,
    /// `s_k`: stored position of node `k` = wrapped position at build + `s_k . L`.
    wrap_shift: Vec<Shift>,
    /// `S^E` in the triangulation's frame (positions wrapped at build); its edges are the
    /// triangulation's own.
    tri_surface: Vec<PeriodicTriangle>,
    /// The sides `tri_surface` is made of, in [`side_order`], and the kinds they were found with (a
    /// repair recomputes only the sides of the tetrahedra it changed).
    sides: Vec<SurfaceSide>,
    sides_kinds: Vec<Kind>,
    /// The same in the frame of the stored positions.
    edges: Vec<PeriodicEdge>,
    surface: Vec<PeriodicTriangle>,
    /// The periods and shear of the checks' frames; its positions stay empty (each check borrows the
    /// positions it tests: [`Connectivity::frame_at`], not a copy of them, 24 bytes per node).
    frame: Frame<'static>,
    /// Which predicates the check must test while the nodes stay near the certificate's reference
    /// (`None` until the first check; see `delaunay::certificate`).
    cert: Option<Certificate>,
    /// Scratch of the check's selection: node displacements and their maxima per tetrahedron (rounded
    /// up, as the selection compares them).
    scratch: (Vec<Tol>, Vec<Tol>),
    /// Counters of the checks made (diagnostics and benchmarks).
    stats: CheckStats,
    /// The triangulation of the cells alone (parameter `cell_triangulation`), when on.
    cells: Option<Box<CellsSurface>>,
    /// Identifies the current `edges` and `surface`: new (never used before in the process) whenever
    /// they are recomputed, kept by a clone. Force plans made from them are valid while it is unchanged.
    generation: u64,
    /// The self-audit, when on ([`Connectivity::set_audit`]).
    audit: Option<Box<Audit>>,
    /// The smallest triangulation (tetrahedra) on which a move that would invert a tetrahedron is
    /// halved locally first: [`LOCAL_HALVING_TETS`]; tests lower it.
    local_halving_tets: usize,
    /// The nodes' positions (in the triangulation's frame) at the last two whole renewals of the
    /// certificate by the check (`[last, the one before]`), from which the next one predicts where the
    /// nodes are heading; empty when unknown (before them, after a rebuild). In `f32`: only a
    /// prediction is made from them.
    renewed_at: [Vec<Pos32>; 2],
    /// After a check that found the triangulation invalid at its positions: its tests of every item of
    /// its selection, the inverted tetrahedra and the failing faces (`None` on an inconsistent
    /// complex), from which a local halving starts.
    at_invalid: Option<Tested>,
    /// Inside [`Connectivity::refresh`]: `reframe` only notes that it is due (`reframe_due`), and the
    /// refresh makes it once at its end. A step that repairs both triangulations (or makes a move in
    /// halves, a repair each) recomputed the stored-frame edges after each.
    defer_reframe: bool,
    reframe_due: bool,
}

/// What the self-audit of a connectivity found: see [`Connectivity::set_audit`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Audit {
    /// Checks whose selection was compared with testing every predicate.
    pub checks: u64,
    /// Refreshes after which the triangulation was validated (`PeriodicDelaunay::validate`), and event
    /// updates after which its adjacency was (`PeriodicDelaunay::validate_adjacency`).
    pub validations: u64,
    /// How many disagreements or failed validations there were.
    pub findings: u64,
    /// The first eight of them, described.
    pub messages: Vec<String>,
}

/// How many findings an [`Audit`] describes (it counts them all).
const AUDIT_MESSAGES: usize = 8;

impl Audit {
    fn record(&mut self, what: String) {
        self.findings += 1;
        if self.messages.len() < AUDIT_MESSAGES {
            self.messages.push(what);
        }
    }
}

/// The option `cell_triangulation`: a second triangulation, of the cells alone (no ghosts), maintained
/// beside the main one (refreshed with it, following its divisions and deaths). The cell-cell edges and
/// `S^E` are taken from it (as the published code did), so that a ghost slipping between cells neither
/// removes their edge nor opens a hole in the surface; edges with a ghost end come from the main one.
#[derive(Clone, Debug)]
struct CellsSurface {
    conn: Connectivity,
    /// Index in the tissue of the sub-triangulation's node `k` (the non-ghost nodes, in order).
    index: Vec<u32>,
    z_gap: f64,
    /// Scratch: the cells' positions and kinds.
    pos: Vec<Vec3>,
    kinds: Vec<Kind>,
    /// Times it was rebuilt after it was first built (node-set changes not followed incrementally).
    rebuilds: u64,
    /// Scratch of `reframe`: its edges with the tissue's node indices.
    mapped: Vec<PeriodicEdge>,
}

/// How many tetrahedra a selection looks at for the cost of one exact test, in the rent of the
/// certificate's renewal rule (see [`Connectivity::is_delaunay`]'s check).
const LOOKS_PER_TEST: u64 = 8;

/// A renewal due by the rent rule renews only the hot nodes' tetrahedra when their vertex slots are at
/// most `1 / PARTIAL_SHARE` of all (fast local motion: divisions, deaths, a few nodes pushed).
const PARTIAL_SHARE: usize = 4;

/// The deepest midpoint level of the in-place refresh (at most `2^6` sub-moves of one move).
const MIDPOINT_DEPTH: u32 = 6;

/// The local form of the halving (`Connectivity::halve_locally`) is tried on triangulations of at least
/// this many tetrahedra (about 5000 nodes). Below, where a move rarely inverts a tetrahedron, the global
/// form alone is kept: it is the path the paper's scenes were run with, and with `cell_triangulation`
/// a run's trajectory depends on the repair path (README, "Known problems"), so their figures stay
/// reproducible; above, the local form keeps the cost per node from growing with the node count.
const LOCAL_HALVING_TETS: usize = 32_768;

/// Triangulations of at least this many tetrahedra are renumbered in spatial order when they are built
/// or rebuilt ([`PeriodicDelaunay::order_spatially`]): their arrays outgrow the caches (at 10^5 nodes
/// the tetrahedra and their adjacency are ~80 MB), and a check's or a renewal's look across a face then
/// misses the cache unless the neighbour is stored nearby (`epi-bench --only scale`, the connectivity per
/// node-step: 10^5 nodes 2288-2351 -> 1907-1916 ns, 10^6 2973-3009 -> 2303-2472; BENCHMARKS.md,
/// "Session 11"). Below, the order is the build's: no gain
/// there, and the repair path (which follows the tetrahedra's indices) of the paper's scenes, on which
/// their trajectories with `cell_triangulation` depend, stays the one their figures were made with.
const SPATIAL_ORDER_TETS: usize = 32_768;

/// [`PeriodicDelaunay::order_spatially`] on a triangulation of at least [`SPATIAL_ORDER_TETS`]
/// tetrahedra, before anything holds their indices (a build, a rebuild).
fn order_if_large(tri: &mut PeriodicDelaunay) {
    if tri.tetrahedra().len() >= SPATIAL_ORDER_TETS {
        tri.order_spatially();
    }
}

/// What tests of predicates found without stopping at an inverted tetrahedron: the inverted
/// tetrahedra, and the failing faces `(t, k)` (each from the smaller of its two tetrahedra).
type Tested = (Vec<u32>, Failing);

/// Failing faces `(t, k)`, each from the smaller of its two tetrahedra.
type Failing = Vec<(u32, u8)>;

/// How many midpoint states a local halving tries, each with the vertices of the tetrahedra the one
/// before inverted added to those halved (or, when they were all halved, those going half as far).
const S1_TRIES: usize = 6;

/// The source of [`Connectivity::generation`] values.
static GENERATIONS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// What the Delaunay checks of a connectivity have done since it was built.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CheckStats {
    /// Checks made.
    pub checks: u64,
    /// Exact predicate evaluations (orientations and in-sphere tests) they made.
    pub tested: u64,
    /// Predicates they would have made without the certificate.
    pub total: u64,
    /// Certificates computed from scratch (every predicate's tolerance).
    pub renewals: u64,
    /// Checks since the last renewal.
    pub since_renewal: u64,
    /// Exact predicate evaluations since the last renewal.
    pub tested_since_renewal: u64,
    /// Tetrahedra the selections since the last renewal looked at.
    pub looked_since_renewal: u64,
    /// Checks whose certificate spared every predicate without looking at a tetrahedron (no node moved
    /// as far as the smallest tolerance around it).
    pub untouched: u64,
    /// Checks that looked only at the tetrahedra of the nodes that moved that far.
    pub local: u64,
    /// Renewals of the hot nodes' tetrahedra only (see [`Connectivity::is_delaunay`]'s check).
    pub partial_renewals: u64,
    /// Moves made in two halves in place because a tetrahedron would have been inverted at the end
    /// (each level of the recursion counts once).
    pub halved: u64,
    /// Of those, the moves halved in the local form (only the inverting tetrahedra's vertices half-way
    /// first; see `Connectivity::halve_locally`).
    pub local_halved: u64,
}

/// The outcome of the exact check of a maintained triangulation against moved positions.
enum Check {
    /// Every tetrahedron positive and every face locally Delaunay.
    Delaunay,
    /// Every tetrahedron positive; these faces `(t, k)` are not locally Delaunay.
    Fails(Vec<(u32, u8)>),
    /// A tetrahedron is flat or inverted (or the complex is inconsistent): flips cannot repair it.
    Invalid,
}

/// Exact tests made one by one ([`Connectivity::test_item`]): the failing faces, the inverted
/// tetrahedra, whether the complex is inconsistent (a face without a vertex across), and how many
/// items were handed in.
#[derive(Default)]
struct Tests {
    fails: Vec<(u32, u8)>,
    inverted: Vec<u32>,
    inconsistent: bool,
    items: usize,
}

impl Tests {
    /// Whether the triangulation is not valid at the positions: an inverted tetrahedron, or an
    /// inconsistent complex.
    fn invalid(&self) -> bool {
        self.inconsistent || !self.inverted.is_empty()
    }

    /// The check's answer: the failing faces in increasing order (the repair starts from them), whatever
    /// the order of the items.
    fn outcome(mut self) -> Check {
        if self.invalid() {
            Check::Invalid
        } else if self.fails.is_empty() {
            Check::Delaunay
        } else {
            self.fails.sort_unstable();
            self.fails.dedup();
            Check::Fails(self.fails)
        }
    }
}

/// The steadiness above which a whole renewal predicts the nodes' motion (see [`steadiness`]).
const STEADY: f64 = 0.5;

/// A position kept only to predict motion from (the positions at the last renewals): in `f32`, 12
/// bytes per node instead of 24 (any reference is sound, so the rounding costs nothing but a little of
/// the prediction's precision, about `10^-7` of the coordinates).
type Pos32 = [f32; 3];

/// `p` rounded to a [`Pos32`].
fn narrow(p: Vec3) -> Pos32 {
    p.map(|x| x as f32)
}

/// How steadily the nodes moved over the last two intervals between renewals, from their positions at
/// the three renewals (`now(i)` for `i < n`, `last`, `before`): `sum_i d_i . e_i / sum_i |d_i| |e_i|` with
/// `d = now - last`, `e = last - before`, 1 for motion that keeps its direction, about 0 for a random
/// walk; 0 when the arrays do not match `n` or nothing moved (and for NaN).
fn steadiness(n: usize, now: impl Fn(usize) -> Vec3, last: &[Pos32], before: &[Pos32]) -> f64 {
    if last.len() != n || before.len() != n {
        return 0.0;
    }
    let (mut dot, mut norms) = (0.0, 0.0);
    for (i, (b, c)) in last.iter().zip(before).enumerate() {
        let a = now(i);
        let (b, c) = (b.map(f64::from), c.map(f64::from));
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let e = [b[0] - c[0], b[1] - c[1], b[2] - c[2]];
        dot += d[0] * e[0] + d[1] * e[1] + d[2] * e[2];
        norms += (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
            * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    }
    let s = dot / norms;
    if s.is_finite() {
        s
    } else {
        0.0
    }
}

/// The stored position `p` of a node with wrap shift `s` in the triangulation's frame, `p - s . (lx, ly)`
/// (rounded).
#[inline]
fn in_frame(p: Vec3, s: Shift, lx: f64, ly: f64) -> Vec3 {
    [p[0] - s[0] as f64 * lx, p[1] - s[1] as f64 * ly, p[2]]
}

/// The midpoint, in the stored frame, of a node's move from `q` (its position in the triangulation's
/// frame) to `p` (stored, wrap shift `s`): node k's stored position is its position in the
/// triangulation's frame plus `ws[k] . L`.
#[inline]
fn stored_midpoint(p: Vec3, q: Vec3, s: Shift, lx: f64, ly: f64) -> Vec3 {
    [
        0.5 * (p[0] + q[0] + s[0] as f64 * lx),
        0.5 * (p[1] + q[1] + s[1] as f64 * ly),
        0.5 * (p[2] + q[2]),
    ]
}

/// Positions in the stored frame, in the triangulation's frame.
fn in_frames(pos: &[Vec3], ws: &[Shift], lx: f64, ly: f64) -> Vec<Vec3> {
    into_frame(pos.to_vec(), ws, lx, ly)
}

/// [`in_frames`] in place: the stored positions `pos` moved to the triangulation's frame (not a second
/// list of 24 bytes per node in a halving's transient).
fn into_frame(mut pos: Vec<Vec3>, ws: &[Shift], lx: f64, ly: f64) -> Vec<Vec3> {
    for (p, &s) in pos.iter_mut().zip(ws) {
        *p = in_frame(*p, s, lx, ly);
    }
    pos
}

/// A per-node array through the events of [`Connectivity::follow`]: the entries of the parents and of
/// the `daughters` appended after the `n_old` nodes set to `at`, those of the dropped nodes (`keep`
/// false) removed.
fn follow_node_array<T>(
    v: &mut Vec<T>,
    parents: &[usize],
    daughters: usize,
    n_old: usize,
    keep: &[bool],
    at: impl Fn(usize) -> T,
) {
    for &p in parents {
        v[p] = at(p);
    }
    v.extend((n_old..n_old + daughters).map(&at));
    let mut i = 0;
    v.retain(|_| {
        i += 1;
        keep[i - 1]
    });
}

/// The sorted union of two lists of edges (each sorted here first if it is not), into `a` (in place:
/// the merge of [`crate::delaunay::merge`], without a third list).
fn merge_sorted_into(a: &mut Vec<PeriodicEdge>, b: &mut [PeriodicEdge]) {
    for v in [&mut a[..], &mut b[..]] {
        if !v.windows(2).all(|w| w[0] <= w[1]) {
            v.sort_unstable();
        }
    }
    crate::delaunay::merge_into_by(a, b, PeriodicEdge::cmp);
}

/// Maps a triangulation error to the engine's error, keeping its message.
fn geometry_error(e: DelaunayError) -> Error {
    match e {
        DelaunayError::NonFinite { .. }
        | DelaunayError::InvalidBox { .. }
        | DelaunayError::InvalidGap { .. } => Error::invalid(e.to_string()),
        _ => Error::Geometry(e.to_string()),
    }
}

impl Connectivity {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.within("tri", |p| self.tri.heap(p));
        p.vec("wrap_shift", &self.wrap_shift);
        p.vec("tri_surface", &self.tri_surface);
        p.vec("sides", &self.sides);
        p.vec("sides_kinds", &self.sides_kinds);
        p.vec("edges", &self.edges);
        p.vec("surface", &self.surface);
        if let Some(c) = &self.cert {
            p.within("cert", |p| c.heap(p));
        }
        p.vec("scratch.delta", &self.scratch.0);
        p.vec("scratch.dm", &self.scratch.1);
        p.vec("renewed_at[0]", &self.renewed_at[0]);
        p.vec("renewed_at[1]", &self.renewed_at[1]);
        if let Some(c) = &self.cells {
            p.within("cells", |p| {
                c.conn.heap(p);
                p.vec("index", &c.index);
                p.vec("pos", &c.pos);
                p.vec("kinds", &c.kinds);
            });
        }
    }

    /// Triangulates `pos` (any frame: wrapped internally) and extracts the edges and `S^E`.
    pub fn build(
        pos: &[Vec3],
        kinds: &[Kind],
        bbox: PeriodicBox,
        z_gap: f64,
    ) -> Result<Connectivity> {
        Self::build_with_period(pos, kinds, bbox, z_gap, None)
    }

    /// As [`Connectivity::build`], with an explicit z period of the triangulation's 3-torus (restoring a
    /// checkpoint rebuilds the same triangulation).
    pub fn build_with_period(
        pos: &[Vec3],
        kinds: &[Kind],
        bbox: PeriodicBox,
        z_gap: f64,
        lz: Option<f64>,
    ) -> Result<Connectivity> {
        if pos.len() != kinds.len() {
            return Err(Error::invalid(format!(
                "{} positions for {} kinds",
                pos.len(),
                kinds.len()
            )));
        }
        let mut wrapped = Vec::with_capacity(pos.len());
        let mut wrap_shift = Vec::with_capacity(pos.len());
        for p in pos {
            let (w, s) = bbox.wrap(*p);
            wrapped.push(w);
            wrap_shift.push(s);
        }
        let mut tri = PeriodicDelaunay::build_with(&wrapped, bbox, &Options { gap: z_gap, lz })
            .map_err(geometry_error)?;
        order_if_large(&mut tri);
        let frame = tri.frame(Vec::new());
        let mut c = Connectivity {
            tri,
            wrap_shift,
            tri_surface: Vec::new(),
            sides: Vec::new(),
            sides_kinds: Vec::new(),
            edges: Vec::new(),
            surface: Vec::new(),
            frame,
            cert: None,
            scratch: (Vec::new(), Vec::new()),
            stats: CheckStats::default(),
            cells: None,
            generation: 0,
            audit: None,
            local_halving_tets: LOCAL_HALVING_TETS,
            renewed_at: [Vec::new(), Vec::new()],
            at_invalid: None,
            defer_reframe: false,
            reframe_due: false,
        };
        c.resurface(kinds, None);
        c.reframe();
        Ok(c)
    }

    /// Switches the option `cell_triangulation` on or off for the tissue at `pos`, `kinds`: on, the
    /// cell-cell edges and `S^E` are taken from a triangulation of the cells alone (built here and
    /// maintained with this one); off, from this triangulation of all nodes (MODEL.md). On error nothing
    /// changes.
    pub fn set_cell_triangulation(
        &mut self,
        on: bool,
        pos: &[Vec3],
        kinds: &[Kind],
        z_gap: f64,
    ) -> Result<()> {
        if !on {
            self.cells = None;
            self.reframe();
            return Ok(());
        }
        let mut c = CellsSurface::build(pos, kinds, self.tri.periodic_box(), z_gap)?;
        c.conn.set_audit(self.audit.is_some());
        self.cells = Some(Box::new(c));
        self.reframe();
        Ok(())
    }

    /// Switches the self-audit on (a fresh, empty record) or off. On, every check also tests every
    /// predicate and compares the outcome with that of the certificate's selection (the same verdict and
    /// the same failing faces), every refresh ends by validating the triangulation at the positions
    /// (`PeriodicDelaunay::validate`: exact Delaunay, stored adjacency, topology), and every update
    /// through events validates the adjacency; the cells-only triangulation, when on, is audited too.
    /// What disagrees is recorded ([`Connectivity::audit`]), never acted on: the audit only watches.
    /// It costs a full test and a validation per step: for tests and debugging, off by default.
    pub fn set_audit(&mut self, on: bool) {
        self.audit = on.then(Box::default);
        if let Some(c) = self.cells.as_mut() {
            c.conn.set_audit(on);
        }
    }

    /// The self-audit's record, with the cells-only triangulation's findings added (its messages
    /// prefixed `cells:`), or `None` when the audit is off.
    pub fn audit(&self) -> Option<Audit> {
        let mut a = (**self.audit.as_ref()?).clone();
        if let Some(b) = self.cells.as_ref().and_then(|c| c.conn.audit()) {
            a.checks += b.checks;
            a.validations += b.validations;
            a.findings += b.findings;
            for m in b.messages {
                if a.messages.len() < AUDIT_MESSAGES {
                    a.messages.push(format!("cells: {m}"));
                }
            }
        }
        Some(a)
    }

    /// Carries the audit of `old` (a connectivity this one replaces, as a rebuild does) over: on here
    /// when it was on there, with its record so far (the cells-only triangulation's included).
    pub(crate) fn adopt_audit(&mut self, old: &Connectivity) {
        if let Some(a) = old.audit() {
            self.set_audit(true);
            self.audit = Some(Box::new(a));
        }
    }

    /// With the audit on: validates the triangulation at the stored positions `pos` (`Some`), or its
    /// adjacency alone (`None`), and records a failure as found `after {when}`.
    fn audit_validate(&mut self, pos: Option<&[Vec3]>, when: &str) {
        if self.audit.is_none() {
            return;
        }
        let r = match pos {
            Some(pos) if pos.len() == self.wrap_shift.len() => {
                let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
                let at: Vec<Vec3> = pos
                    .iter()
                    .zip(&self.wrap_shift)
                    .map(|(&p, &s)| in_frame(p, s, lx, ly))
                    .collect();
                self.tri.validate(&at)
            }
            Some(pos) => Err(format!(
                "{} positions for {} nodes",
                pos.len(),
                self.wrap_shift.len()
            )),
            None => self.tri.validate_adjacency(),
        };
        if let Some(a) = self.audit.as_mut() {
            a.validations += 1;
            if let Err(e) = r {
                a.record(format!("after {when}: {e}"));
            }
        }
    }

    /// Whether the cell-cell edges and `S^E` come from the triangulation of the cells alone (option
    /// `cell_triangulation`).
    pub fn cell_triangulation(&self) -> bool {
        self.cells.is_some()
    }

    /// With `cell_triangulation`, how often its cells-only triangulation was rebuilt from scratch
    /// (divisions and deaths are followed without one; a refused change or a host's node-set change
    /// rebuilds it).
    pub fn cell_triangulation_rebuilds(&self) -> Option<u64> {
        self.cells.as_ref().map(|c| c.rebuilds)
    }

    /// With `cell_triangulation`, the z period of its cells-only triangulation (diagnostics: its upper
    /// hull depends on it).
    pub fn cell_triangulation_lz(&self) -> Option<f64> {
        self.cells.as_ref().map(|c| c.conn.tri.lz())
    }

    /// Brings the cells-only triangulation (when on) to `pos`: refreshed when the node set is the one it
    /// was built for (`same_nodes`), else rebuilt (divisions and deaths are followed incrementally by
    /// [`Connectivity::follow_events`]; a host's node-set change rebuilds it).
    fn sync_cells(&mut self, pos: &[Vec3], kinds: &[Kind], same_nodes: bool) -> Result<()> {
        let Some(c) = self.cells.as_mut() else {
            return Ok(());
        };
        let bbox = self.tri.periodic_box();
        if same_nodes && pos.len() == self.wrap_shift.len() {
            c.pos.clear();
            c.pos.extend(c.index.iter().map(|&i| pos[i as usize]));
            if matches!(c.conn.refresh(&c.pos, &c.kinds)?, UpdateOutcome::Kept) {
                // Its edges and S^E are unchanged (and the main one reframed itself if it changed):
                // nothing to recompute, and the generation (force plans) stays.
                return Ok(());
            }
        } else {
            let rebuilds = c.rebuilds + 1;
            let fresh = CellsSurface::build(pos, kinds, bbox, c.z_gap)?;
            let audit = c.conn.audit.take();
            **c = fresh;
            c.rebuilds = rebuilds;
            // The audit's record carries over to the rebuilt triangulation.
            c.conn.audit = audit;
        }
        self.reframe();
        Ok(())
    }

    /// Brings the connectivity up to date with moved nodes: kept when it is still Delaunay
    /// ([`Connectivity::is_delaunay`]); otherwise repaired in place by flips from the failing faces
    /// (`PeriodicDelaunay::repair_mapped`), or, when that cannot be done (a tetrahedron inverted, a face
    /// no flip removes), repaired or rebuilt by the triangulation's `update`. On error nothing changes.
    pub fn refresh(&mut self, pos: &[Vec3], kinds: &[Kind]) -> Result<UpdateOutcome> {
        // The stored-frame edges and triangles are recomputed once, at the end (on an error too: what
        // changed before it is then described).
        self.defer_reframe = true;
        let r = self.refresh_and_sync(pos, kinds);
        self.defer_reframe = false;
        if std::mem::take(&mut self.reframe_due) {
            self.reframe();
        }
        r
    }

    /// [`Connectivity::refresh`] but for the deferred `reframe`.
    fn refresh_and_sync(&mut self, pos: &[Vec3], kinds: &[Kind]) -> Result<UpdateOutcome> {
        let outcome = self.refresh_all_nodes(pos, kinds)?;
        self.audit_validate(Some(pos), "a refresh");
        self.sync_cells(pos, kinds, true)?;
        Ok(outcome)
    }

    /// [`Connectivity::refresh`] of the triangulation of all nodes.
    fn refresh_all_nodes(&mut self, pos: &[Vec3], kinds: &[Kind]) -> Result<UpdateOutcome> {
        match self.move_in_place(None, pos, kinds, 0) {
            Some(0) => return Ok(UpdateOutcome::Kept),
            Some(flips) => return Ok(UpdateOutcome::Repaired { flips }),
            None => {}
        }
        let bbox = self.tri.periodic_box();
        let mut wrapped = Vec::with_capacity(pos.len());
        let mut shifts = Vec::with_capacity(pos.len());
        for p in pos {
            let (w, s) = bbox.wrap(*p);
            wrapped.push(w);
            shifts.push(s);
        }
        let mut tri = self.tri.clone();
        let outcome = tri.update(&wrapped).map_err(geometry_error)?;
        order_if_large(&mut tri);
        self.tri = tri;
        self.wrap_shift = shifts;
        self.renewed_at = [Vec::new(), Vec::new()];
        self.renew_certificate(self.tri.positions().to_vec());
        self.resurface(kinds, None);
        self.frame.len = [bbox.lx, bbox.ly, self.tri.lz()];
        self.frame.shear = self.tri.shear();
        self.reframe();
        Ok(outcome)
    }

    /// The in-place refresh: the check at `to` (stored positions), then, when faces fail, the flip
    /// repair from them (`PeriodicDelaunay::repair_mapped`). When a tetrahedron would be inverted at
    /// `to`, the move from `from` (positions in the triangulation's frame at which it is Delaunay; by
    /// default its own, those it was last built, repaired or changed at) is made in two halves, each
    /// refreshed in the same way, recursively to `MIDPOINT_DEPTH` levels: a sliver that flattens on the
    /// way is, just before, no longer Delaunay, so flips at the midpoint remove it before it inverts. On
    /// triangulations of at least `LOCAL_HALVING_TETS` tetrahedra only the inverting tetrahedra's
    /// vertices are halved, where that applies ([`Connectivity::halve_locally`]).
    /// Returns the flips made, or `None` when this cannot be done (a failed repair, an inversion at the
    /// deepest level); the triangulation is then valid and Delaunay at the last position reached.
    fn move_in_place(
        &mut self,
        from: Option<&[Vec3]>,
        to: &[Vec3],
        kinds: &[Kind],
        depth: u32,
    ) -> Option<usize> {
        match self.check(to) {
            Check::Delaunay => Some(0),
            Check::Fails(seeds) => self.repair_from(to, &seeds, kinds),
            Check::Invalid => {
                if depth < MIDPOINT_DEPTH && self.tri.tetrahedra().len() >= self.local_halving_tets
                {
                    if let Some(r) = self.halve_locally(from, to, kinds, depth) {
                        return r;
                    }
                }
                self.halve_globally(from, to, kinds, depth)
            }
        }
    }

    /// The flip repair from the failing faces `seeds` at the stored positions `at`, with the
    /// certificate, edges and surface brought up to date; the flips made, or `None` when the flips
    /// cannot repair it (the triangulation is then unchanged).
    fn repair_from(&mut self, at: &[Vec3], seeds: &[(u32, u8)], kinds: &[Kind]) -> Option<usize> {
        let f = self.frame_at(at);
        let rep = self.tri.repair_mapped(&f, &self.wrap_shift, seeds).ok()?;
        match self.cert.as_mut() {
            Some(c) => self.tri.recertify_changed(c, &rep.changed),
            None => self.renew_certificate(self.tri.positions().to_vec()),
        }
        self.resurface(kinds, Some(&rep.changed));
        self.reframe();
        Some(rep.flips)
    }

    /// [`Connectivity::repair_from`] when some face fails, else nothing to do (no flips).
    fn repair_if_any(&mut self, at: &[Vec3], fails: &[(u32, u8)], kinds: &[Kind]) -> Option<usize> {
        if fails.is_empty() {
            Some(0)
        } else {
            self.repair_from(at, fails, kinds)
        }
    }

    /// The frame of the predicates at the stored positions `pos` (borrowed).
    fn frame_at<'p>(&self, pos: &'p [Vec3]) -> Frame<'p> {
        Frame {
            base: Cow::Borrowed(pos),
            len: self.frame.len,
            shear: self.frame.shear,
        }
    }

    /// The local form of the halving in [`Connectivity::move_in_place`], tried first when the move
    /// `from -> to` would invert a tetrahedron (the check at `to` just made, whose tests of its whole
    /// selection it left in `at_invalid`): only the vertices `V` of the tetrahedra inverted at `to` go
    /// half-way, every other node goes all the way (the state `S1`); then `V` goes the rest
    /// ([`Connectivity::finish_locally`]).
    ///
    /// Why only local tests are needed: a predicate without a node of `V` has the same points at `S1`
    /// as at `to`, so the selection's tests at `to` (every one made, not stopped at the first inverted
    /// tetrahedron) already decide it there, and those the selection spared are certified; so `S1` needs
    /// the faces failing at `to` without a node of `V` plus a test of the orientation and the four faces
    /// of every tetrahedron with a vertex in `V` (a tetrahedron inverted there adds its vertices to `V`,
    /// and `S1` is tried again). After the repair at `S1` (Delaunay there), the rest of the move moves
    /// only `V`: again only the tetrahedra with a vertex in `V` can change. So a halving costs one
    /// selection instead of three (the global form checks the midpoint and `to` in full), which is what
    /// keeps the cost per node from growing with the node count: with more tetrahedra, some one inverts
    /// on nearly every step.
    ///
    /// `None` when it does not apply and nothing was changed (an inconsistent complex, `V` too large, or
    /// tetrahedra still inverted at `S1` after `S1_TRIES` tries): the caller halves globally. Otherwise
    /// the result of the move, as [`Connectivity::move_in_place`] returns it.
    fn halve_locally(
        &mut self,
        from: Option<&[Vec3]>,
        to: &[Vec3],
        kinds: &[Kind],
        depth: u32,
    ) -> Option<Option<usize>> {
        let n = to.len();
        if self.wrap_shift.len() != n
            || self.tri.positions().len() != n
            || from.is_some_and(|f| f.len() != n)
        {
            return None;
        }
        // The check at `to` just made tested every item of its selection (`at_invalid`).
        let (inverted, fails) = self.at_invalid.take()?;
        // From `from`, or from the triangulation's own positions (read in place: nothing changes
        // them before the midpoint is made).
        let mut in_v = vec![false; n];
        self.mark_vertices(&inverted, &mut in_v, None);
        let start = from.unwrap_or(self.tri.positions());
        let (s1, fails_s1) = self.local_midpoint(start, to, &mut in_v, None)?;
        let tets = self.tri.tetrahedra();
        let involves_v = |t: u32, k: u8| {
            let tu = t as usize;
            tets.tets(tu).iter().any(|&i| in_v[i as usize])
                || self
                    .tri
                    .opposite(tu, k as usize)
                    .map_or(true, |far| in_v[far.0 as usize])
        };
        let mut seeds: Vec<(u32, u8)> = fails
            .into_iter()
            .filter(|&(t, k)| !involves_v(t, k))
            .collect();
        self.stats.halved += 1;
        self.stats.local_halved += 1;
        seeds.extend(fails_s1);
        seeds.sort_unstable();
        seeds.dedup();
        let Some(first) = self.repair_if_any(&s1, &seeds, kinds) else {
            return Some(None);
        };
        let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
        let s1_frame = into_frame(s1, &self.wrap_shift, lx, ly);
        Some(
            self.finish_locally(&s1_frame, to, &in_v, kinds, depth + 1)
                .map(|f| first + f),
        )
    }

    /// Marks in `mark` the vertices of the tetrahedra `tets` (only those with `among[i]`, when given);
    /// returns how many were newly marked.
    fn mark_vertices(&self, tets: &[u32], mark: &mut [bool], among: Option<&[bool]>) -> usize {
        let mut added = 0;
        for &t in tets {
            for i in self.tri.tetrahedra().tets(t as usize) {
                let i = i as usize;
                if !mark[i] && among.map_or(true, |a| a[i]) {
                    mark[i] = true;
                    added += 1;
                }
            }
        }
        added
    }

    /// The midpoint state of a local halving from `start` (positions in the triangulation's frame at
    /// which it is Delaunay) to `to` (stored): the nodes marked in `half` half-way, every other node at
    /// `to` (of which only the `movers`, all nodes when `None`, were not there already). The tetrahedra
    /// around the movers are tested there; one inverted adds its vertices (movers only) to `half`, or,
    /// when they are all halved already, the halved nodes go half as far (a quarter of the way, ...),
    /// and the state is tried again, up to `S1_TRIES` times. Returns the state (stored frame) with the
    /// failing faces found around the movers; `None` when no try is free of inversions, `half` grows
    /// past an eighth of the nodes or the complex is inconsistent (the triangulation is unchanged).
    fn local_midpoint(
        &self,
        start: &[Vec3],
        to: &[Vec3],
        half: &mut [bool],
        movers: Option<&[bool]>,
    ) -> Option<(Vec<Vec3>, Failing)> {
        let n = to.len();
        let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
        // The halved nodes go 1/2^h of the way; h grows when an inversion involves only nodes that
        // are halved already.
        let mut h = 1;
        for _ in 0..S1_TRIES {
            let nv = half.iter().filter(|&&b| b).count();
            // A large share moving gains nothing over the global form.
            if nv == 0 || 8 * nv > n {
                return None;
            }
            let ws = &self.wrap_shift;
            let state: Vec<Vec3> = (0..n)
                .map(|i| {
                    if half[i] {
                        (0..h).fold(to[i], |p, _| stored_midpoint(p, start[i], ws[i], lx, ly))
                    } else {
                        to[i]
                    }
                })
                .collect();
            let around = self.tetrahedra_at(movers.unwrap_or(half));
            let (inverted, fails) = self.test_tetrahedra(&self.frame_at(&state), &around)?;
            if inverted.is_empty() {
                return Some((state, fails));
            }
            if self.mark_vertices(&inverted, half, movers) == 0 {
                h += 1;
            }
        }
        None
    }

    /// The rest of a local halving: the triangulation is Delaunay at `start` (positions in its frame),
    /// where every node but the `movers` is already at `to`. Only the tetrahedra around the movers are
    /// tested at `to`; an inversion there is halved locally again (its vertices half-way from `start`,
    /// the other movers all the way), down to `MIDPOINT_DEPTH`, and globally from `start` where that does
    /// not apply. Returns the flips made, or `None` as [`Connectivity::move_in_place`] does.
    fn finish_locally(
        &mut self,
        start: &[Vec3],
        to: &[Vec3],
        movers: &[bool],
        kinds: &[Kind],
        depth: u32,
    ) -> Option<usize> {
        let around = self.tetrahedra_at(movers);
        let (inverted, fails) = self.test_tetrahedra(&self.frame_at(to), &around)?;
        if inverted.is_empty() {
            let flips = self.repair_if_any(to, &fails, kinds)?;
            // Delaunay at `to`, reached without a full check: the renewal rule as after one.
            self.renew_if_due(to);
            return Some(flips);
        }
        if depth < MIDPOINT_DEPTH {
            let mut half = vec![false; to.len()];
            self.mark_vertices(&inverted, &mut half, Some(movers));
            if let Some((mid, fails)) = self.local_midpoint(start, to, &mut half, Some(movers)) {
                self.stats.halved += 1;
                self.stats.local_halved += 1;
                let first = self.repair_if_any(&mid, &fails, kinds)?;
                let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
                let mid_frame = into_frame(mid, &self.wrap_shift, lx, ly);
                return self
                    .finish_locally(&mid_frame, to, &half, kinds, depth + 1)
                    .map(|f| first + f);
            }
        }
        self.halve_globally(Some(start), to, kinds, depth)
    }

    /// The global form of the halving: the move `from -> to` (see [`Connectivity::move_in_place`]) in two
    /// halves, every node to its midpoint first.
    fn halve_globally(
        &mut self,
        from: Option<&[Vec3]>,
        to: &[Vec3],
        kinds: &[Kind],
        depth: u32,
    ) -> Option<usize> {
        let own;
        let from = match from {
            Some(f) => f,
            None => {
                own = self.tri.positions().to_vec();
                &own
            }
        };
        let ws = &self.wrap_shift;
        if depth >= MIDPOINT_DEPTH || from.len() != to.len() || ws.len() != to.len() {
            return None;
        }
        let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
        // The midpoint in the stored frame, and in the triangulation's.
        let mid: Vec<Vec3> = to
            .iter()
            .zip(from)
            .zip(ws)
            .map(|((&p, &q), &s)| stored_midpoint(p, q, s, lx, ly))
            .collect();
        let mid_frame = in_frames(&mid, ws, lx, ly);
        self.stats.halved += 1;
        let first = self.move_in_place(Some(from), &mid, kinds, depth + 1)?;
        let second = self.move_in_place(Some(&mid_frame), to, kinds, depth + 1)?;
        Some(first + second)
    }

    /// The tetrahedra with a vertex `i` with `mark[i]`.
    fn tetrahedra_at(&self, mark: &[bool]) -> Vec<u32> {
        self.tri
            .tetrahedra()
            .iter()
            .enumerate()
            .filter(|(_, v)| v.iter().any(|im| mark[im.0 as usize]))
            .map(|(t, _)| t as u32)
            .collect()
    }

    /// Follows the tissue's divisions and removals without rebuilding: each parent `parents[k]` (an old
    /// index) was replaced by daughter a at its index and daughter b appended (the `k`-th appended
    /// node), then the nodes with `removed[e]` (over the old indices followed by the appended ones) were
    /// dropped, keeping the order. `pos` and `kinds` are the tissue's new arrays.
    ///
    /// In the triangulation: the parents and the dead are removed (their stars retriangulated), the
    /// daughters inserted (Bowyer–Watson), the indices compacted; every node keeps the position it had
    /// at the last refresh except the daughters, so the next [`Connectivity::refresh`] brings the moves
    /// (the certificate follows: the changed tetrahedra are recertified). The result is the Delaunay triangulation,
    /// as a rebuild would give it with the same z period. On error (a change the incremental operations
    /// refuse) the connectivity is left unusable and the caller must rebuild it.
    pub fn follow_events(
        &mut self,
        parents: &[usize],
        removed: &[bool],
        pos: &[Vec3],
        kinds: &[Kind],
    ) -> std::result::Result<(), crate::delaunay::Refused> {
        let sources: Vec<Option<usize>> = parents.iter().map(|&p| Some(p)).collect();
        let n_old = self.wrap_shift.len();
        // The cells-only triangulation is out of step until it has followed too: keep it out of the
        // main one's reframing meanwhile.
        let cells = self.cells.take();
        let r = self.follow(parents, &sources, removed, pos, kinds);
        self.cells = cells;
        r?;
        self.audit_validate(None, "following events");
        // The cells-only triangulation follows the same events (its nodes are the non-ghost ones in
        // order, the daughters are cells); rebuilt only if that is refused.
        if self
            .follow_cells(parents, removed, n_old, pos, kinds)
            .is_ok()
        {
            self.reframe();
            return Ok(());
        }
        self.sync_cells(pos, kinds, false).map_err(|_| {
            crate::delaunay::Refused("the cells-only triangulation could not be rebuilt")
        })
    }

    /// [`Connectivity::follow_events`] on the cells-only triangulation, when there is one: the events
    /// mapped to its node indices (`n_old`: the tissue's node count before them).
    fn follow_cells(
        &mut self,
        parents: &[usize],
        removed: &[bool],
        n_old: usize,
        pos: &[Vec3],
        kinds: &[Kind],
    ) -> std::result::Result<(), crate::delaunay::Refused> {
        use crate::delaunay::Refused;
        let Some(c) = self.cells.as_mut() else {
            return Ok(());
        };
        let mut sub_of = vec![u32::MAX; n_old];
        for (k, &i) in c.index.iter().enumerate() {
            if let Some(s) = sub_of.get_mut(i as usize) {
                *s = k as u32;
            }
        }
        let sub_parents = parents
            .iter()
            .map(|&p| match sub_of.get(p) {
                Some(&k) if k != u32::MAX => Ok(k as usize),
                _ => Err(Refused("a parent that is not a cell")),
            })
            .collect::<std::result::Result<Vec<usize>, Refused>>()?;
        if removed.len() != n_old + parents.len() || c.index.iter().any(|&i| i as usize >= n_old) {
            return Err(Refused("event arrays of the wrong length"));
        }
        let mut sub_removed: Vec<bool> = c.index.iter().map(|&i| removed[i as usize]).collect();
        sub_removed.extend_from_slice(&removed[n_old..]);
        let index: Vec<u32> = (0..kinds.len() as u32)
            .filter(|&i| kinds[i as usize] != Kind::Ghost)
            .collect();
        let cpos: Vec<Vec3> = index.iter().map(|&i| pos[i as usize]).collect();
        let ckinds: Vec<Kind> = index.iter().map(|&i| kinds[i as usize]).collect();
        c.conn
            .follow_events(&sub_parents, &sub_removed, &cpos, &ckinds)?;
        c.index = index;
        c.pos = cpos;
        c.kinds = ckinds;
        Ok(())
    }

    /// As [`Connectivity::follow_events`] for a node set changed by a host: the old nodes with
    /// `removed[e]` dropped, `appended` new nodes added after the old ones, the order otherwise kept
    /// (`removed` covers the old nodes and then the appended ones). `pos` and `kinds` are the new arrays.
    pub fn follow_node_set(
        &mut self,
        removed: &[bool],
        appended: usize,
        pos: &[Vec3],
        kinds: &[Kind],
    ) -> std::result::Result<(), crate::delaunay::Refused> {
        let cells = self.cells.take();
        let r = self.follow(&[], &vec![None; appended], removed, pos, kinds);
        self.cells = cells;
        r?;
        self.sync_cells(pos, kinds, false).map_err(|_| {
            crate::delaunay::Refused("the cells-only triangulation could not be rebuilt")
        })
    }

    /// `parents` re-inserted at their own index, `sources.len()` nodes appended (each with the wrap
    /// shift of its source node, or none), then `removed` dropped.
    fn follow(
        &mut self,
        parents: &[usize],
        sources: &[Option<usize>],
        removed: &[bool],
        pos: &[Vec3],
        kinds: &[Kind],
    ) -> std::result::Result<(), crate::delaunay::Refused> {
        use crate::delaunay::Refused;
        let n_old = self.wrap_shift.len();
        let n_ext = n_old + sources.len();
        if removed.len() != n_ext || self.tri.num_nodes() != n_old {
            return Err(Refused("event arrays of the wrong length"));
        }
        if sources.iter().flatten().chain(parents).any(|&p| p >= n_old) {
            return Err(Refused("a parent index out of range"));
        }
        let mut new_index = vec![usize::MAX; n_ext];
        let mut next = 0;
        for (e, &r) in removed.iter().enumerate() {
            if !r {
                new_index[e] = next;
                next += 1;
            }
        }
        if next != pos.len() || next != kinds.len() {
            return Err(Refused("event arrays of the wrong length"));
        }
        let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
        // Every extended node's wrap shift: a daughter takes its parent's.
        let mut ws: Vec<Shift> = self.wrap_shift.clone();
        ws.extend(
            sources
                .iter()
                .map(|s| s.map_or([0, 0], |p| self.wrap_shift[p])),
        );
        let tri_pos = |e: usize| -> Vec3 { in_frame(pos[new_index[e]], ws[e], lx, ly) };
        // The tetrahedra each operation made or moved (final indices after it): their certificates are
        // recomputed at the end; every other tetrahedron keeps its vertices and its tolerances.
        let mut changed: Vec<u32> = Vec::new();
        for &p in parents {
            if removed[p] {
                return Err(Refused("a parent is also removed"));
            }
            changed.extend(self.tri.remove_node(p as u32)?);
        }
        for (e, &r) in removed.iter().enumerate().take(n_old) {
            if r {
                changed.extend(self.tri.remove_node(e as u32)?);
            }
        }
        for &p in parents {
            changed.extend(self.tri.insert_node(p as u32, tri_pos(p))?);
        }
        for k in 0..sources.len() {
            let e = n_old + k;
            if removed[e] {
                return Err(Refused("a new daughter is removed"));
            }
            changed.extend(self.tri.insert_node(e as u32, tri_pos(e))?);
        }
        let keep: Vec<bool> = removed.iter().map(|r| !r).collect();
        self.tri.compact_nodes(&keep)?;
        self.wrap_shift = ws
            .iter()
            .zip(&keep)
            .filter_map(|(s, &k)| k.then_some(*s))
            .collect();
        // The certificate follows: references of the new nodes at their positions, the dropped ones'
        // removed, the changed tetrahedra recertified.
        let daughters = sources.len();
        if let Some(mut c) = self.cert.take() {
            follow_node_array(&mut c.reference, parents, daughters, n_old, &keep, tri_pos);
            let n_t = self.tri.tetrahedra().len() as u32;
            changed.retain(|&t| t < n_t);
            changed.sort_unstable();
            changed.dedup();
            if c.reference.len() == self.tri.num_nodes() {
                self.tri.recertify(&mut c, &changed);
                self.cert = Some(c);
            }
        }
        // The positions at the last renewals follow the same way (a parent and its daughters as if
        // renewed now).
        for r in self.renewed_at.iter_mut() {
            if r.len() == n_old {
                follow_node_array(r, parents, daughters, n_old, &keep, |i| narrow(tri_pos(i)));
            } else {
                r.clear();
            }
        }
        self.resurface(kinds, None);
        self.reframe();
        Ok(())
    }

    /// Recomputes `S^E` (in the triangulation's frame): from every tetrahedron, or, with `changed`
    /// (sorted; the tetrahedra a repair made or moved, every other one below the current count kept its
    /// vertices), from the sides of the others as they were and those of the changed ones anew. The
    /// result is the same either way; the kinds must be those of the last recomputation for the second
    /// (else the first is made).
    fn resurface(&mut self, kinds: &[Kind], changed: Option<&[u32]>) {
        let n_t = self.tri.tetrahedra().len();
        match changed {
            Some(ch) if self.sides_kinds == kinds => {
                self.sides
                    .retain(|s| (s.2 as usize) < n_t && ch.binary_search(&s.2).is_err());
                let mut fresh = Vec::new();
                for &t in ch {
                    surface_sides_of(&self.tri, kinds, t as usize, &mut fresh);
                }
                fresh.sort_unstable_by(side_order);
                // In place (a new list was a transient of 25 bytes per node at 10^5 nodes).
                crate::delaunay::merge_into_by(&mut self.sides, &fresh, side_order);
            }
            _ => {
                self.sides.clear();
                for t in 0..n_t {
                    surface_sides_of(&self.tri, kinds, t, &mut self.sides);
                }
                self.sides.sort_unstable_by(side_order);
                // Patched in place from then on: room for these sides only (not the pushes' doubling).
                self.sides.shrink_to_fit();
                self.sides_kinds.clear();
                self.sides_kinds.extend_from_slice(kinds);
            }
        }
        surface_from_sides(&self.sides, &mut self.tri_surface);
    }

    /// A new certificate at `reference` (positions in the triangulation's frame), and the renewal
    /// rule's counters reset.
    fn renew_certificate(&mut self, reference: Vec<Vec3>) {
        self.cert = Some(self.tri.certificate(reference));
        self.stats.renewals += 1;
        self.reset_rent();
    }

    /// The renewal rule's counters reset (after a renewal, whole or of the hot nodes).
    fn reset_rent(&mut self) {
        self.stats.since_renewal = 0;
        self.stats.tested_since_renewal = 0;
        self.stats.looked_since_renewal = 0;
    }

    /// Recomputes the stored-frame edges and triangles from the triangulation's and the wrap shifts.
    fn reframe(&mut self) {
        if self.defer_reframe {
            self.reframe_due = true;
            return;
        }
        self.generation = GENERATIONS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let ws = &self.wrap_shift;
        self.edges.clear();
        // The triangulation's edges that do not cross the z gap, moved to the stored frame (not kept
        // in the triangulation's frame too: at 10^5 nodes that copy was 99 bytes per node).
        let periodic = self.tri.edges().iter().filter_map(|e| e.periodic_edge());
        // Room for exactly these (plus 1/64 for the growth of a dividing tissue), not the doubling
        // growth of an extend from a filter (up to 2x) nor room for the edges across the z gap too (at
        // 10^5 nodes 11 bytes per node). Counted only when there is no room yet (a pass over every
        // edge after each repair and wrap otherwise); beyond the room kept it grows by 1/64, and a
        // room left far above the count (the tissue shrank) is given back.
        if self.edges.capacity() == 0 {
            let m = self.tri.edges().iter().filter(|e| !e.crosses_gap()).count();
            self.edges.reserve_exact(m + m / 64);
        }
        // With the cells-only triangulation, the cell-cell edges come from it: this one's are skipped
        // here (they were listed, then removed by a pass over the list).
        let is_cell: Vec<bool> = match &self.cells {
            Some(c) => {
                let mut is_cell = vec![false; ws.len()];
                for &i in &c.index {
                    if let Some(b) = is_cell.get_mut(i as usize) {
                        *b = true;
                    }
                }
                is_cell
            }
            None => Vec::new(),
        };
        let cell_cell = |e: &PeriodicEdge| {
            !is_cell.is_empty() && is_cell[e.i as usize] && is_cell[e.j as usize]
        };
        for e in periodic {
            if cell_cell(&e) {
                continue;
            }
            crate::memory::grow_if_full(&mut self.edges, 64, 64);
            let (si, sj) = (ws[e.i as usize], ws[e.j as usize]);
            self.edges.push(PeriodicEdge {
                i: e.i,
                j: e.j,
                shift: [e.shift[0] - sj[0] + si[0], e.shift[1] - sj[1] + si[1]],
            });
        }
        let m = self.edges.len();
        if self.edges.capacity() > m + m / 16 + 64 {
            self.edges.shrink_to(m + m / 64);
        }
        if let Some(c) = self.cells.as_mut() {
            // Cell-cell edges from the cells-only triangulation (its nodes mapped, in the same stored
            // frame), edges with a ghost end from this one; canonical order.
            c.mapped.clear();
            c.mapped.extend(c.conn.edges.iter().map(|e| PeriodicEdge {
                i: c.index[e.i as usize],
                j: c.index[e.j as usize],
                shift: e.shift,
            }));
            // Both lists are sorted but for rare reorderings (the index map is increasing; the wrap
            // shifts can reorder edges between one pair of nodes): merged in place, not sorted whole.
            merge_sorted_into(&mut self.edges, &mut c.mapped);
        }
        self.surface.clear();
        if let Some(c) = &self.cells {
            // The cells-only triangulation's S^E is already in the stored frame: map its nodes.
            self.surface
                .extend(c.conn.surface.iter().map(|t| PeriodicTriangle {
                    v: t.v.map(|k| c.index[k as usize]),
                    shift: t.shift,
                }));
            return;
        }
        self.surface.extend(self.tri_surface.iter().map(|t| {
            let mut shift = [[0; 2]; 3];
            for k in 0..3 {
                let s = ws[t.v[k] as usize];
                shift[k] = [t.shift[k][0] - s[0], t.shift[k][1] - s[1]];
            }
            let base = shift[0];
            for s in shift.iter_mut() {
                *s = [s[0] - base[0], s[1] - base[1]];
            }
            PeriodicTriangle { v: t.v, shift }
        }));
    }

    /// Records that the stored positions were wrapped: node `k` moved by `-removed[k] . L` (its stored
    /// position is now `old - removed[k] . L`). The triangulation is unchanged; the stored-frame edges and
    /// triangles are recomputed.
    pub fn apply_wraps(&mut self, removed: &[Shift]) {
        let wraps: Vec<(u32, Shift)> = removed
            .iter()
            .enumerate()
            .filter(|(_, r)| **r != [0, 0])
            .map(|(k, r)| (k as u32, *r))
            .collect();
        self.apply_wraps_of(&wraps);
    }

    /// [`Connectivity::apply_wraps`] from the nodes that wrapped only: `(k, removed[k])` for each, in
    /// increasing `k` (not a list of every node's, 8 bytes per node, when a few wrap in a step).
    pub fn apply_wraps_of(&mut self, wraps: &[(u32, Shift)]) {
        for &(k, r) in wraps {
            if let Some(s) = self.wrap_shift.get_mut(k as usize) {
                s[0] -= r[0];
                s[1] -= r[1];
            }
        }
        if let Some(c) = self.cells.as_mut() {
            // The cells' own indices of the wrapped nodes (`index` is increasing).
            let sub: Vec<(u32, Shift)> = wraps
                .iter()
                .filter_map(|&(k, r)| c.index.binary_search(&k).ok().map(|j| (j as u32, r)))
                .collect();
            c.conn.apply_wraps_of(&sub);
        }
        self.reframe();
    }

    /// Whether the triangulation is still the Delaunay triangulation of the stored positions `pos`: every
    /// tetrahedron positively oriented and every face locally Delaunay (the far vertex of the neighbour
    /// outside the circumsphere, in the perturbed sense), with the exact predicates of the build. On a valid
    /// triangulation local Delaunay implies Delaunay, so this is exact and needs no search.
    ///
    /// While every node is within the certificate's skin of its reference position, only the watched
    /// predicates are tested (the others are certified unchanged, see `delaunay::certificate`); otherwise
    /// everything is tested, and on success the certificate is renewed at `pos`. The answer is the same
    /// either way.
    pub fn is_delaunay(&mut self, pos: &[Vec3]) -> bool {
        matches!(self.check(pos), Check::Delaunay)
    }

    /// The check of [`Connectivity::is_delaunay`], with the failing faces.
    ///
    /// With a certificate, only the predicates it does not spare are tested. The certificate is renewed
    /// (every tolerance recomputed, about three times the cost of testing everything) when there is
    /// none, or when the checks since the last renewal have together tested twice as many predicates
    /// as there are (the tests a renewal would have spared have then cost about as much as it does:
    /// the rent-or-buy rule; the tetrahedra their selections looked at count too,
    /// `LOOKS_PER_TEST` of them as one test, so that slow motion that keeps every test spared but makes
    /// each selection look at many tetrahedra renews too) and at least 4 checks have passed (so that
    /// motion too fast for any certificate does not renew every other step). A renewal so due renews
    /// only the hot nodes (those whose displacement reaches the smallest tolerance of their
    /// tetrahedra) and their tetrahedra when those hold at most `1 / PARTIAL_SHARE` of the vertex
    /// slots (`PeriodicDelaunay::rereference`; as sound as a whole renewal). A whole renewal after
    /// steady motion (the last two intervals between renewals moved the nodes the same way: steadiness
    /// above `STEADY`) is made at the positions the nodes will reach half an interval ahead at their
    /// velocities since the last one, not at the current ones: 15-25% fewer renewals and tests in the
    /// relaxation and renewing scenes (BENCHMARKS.md). A whole renewal so due keeps, lowered, the
    /// tolerances that the move of the reference leaves sound (`PeriodicDelaunay::renew`) and
    /// computes the others.
    fn check(&mut self, pos: &[Vec3]) -> Check {
        if pos.len() != self.wrap_shift.len() {
            return Check::Invalid;
        }
        self.at_invalid = None;
        let f = self.frame_at(pos);
        let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
        let ws = &self.wrap_shift;
        // Node i's position in the triangulation's frame (rounded; only compared with the tolerances).
        let current = |i: usize| -> Vec3 { in_frame(pos[i], ws[i], lx, ly) };
        let n_tets = self.tri.tetrahedra().len();
        // Orientations plus faces counted once.
        let total = 3 * n_tets;
        // Every selected item is tested as it is selected (not listed: at 10^5 nodes the list was 40
        // bytes per node, up to 80 in a transient): orientations, and faces from the smaller of their
        // two tetrahedra. Without a certificate, every predicate is.
        let (check, tested) = match &self.cert {
            Some(c) if c.tol.len() == n_tets && n_tets <= MAX_SELECTABLE => {
                let (mut delta, mut dm) = (
                    std::mem::take(&mut self.scratch.0),
                    std::mem::take(&mut self.scratch.1),
                );
                let mut run = Tests::default();
                let (_, scan, looked) = {
                    let this = &*self;
                    let mut sink = Sink(|x| {
                        let (t, k) = unselected(x);
                        this.test_item(&f, t, k, &mut run);
                    });
                    c.select_into(&self.tri, current, &mut delta, &mut dm, &mut sink, true)
                        .unwrap_or((0, Scan::Full, 0))
                };
                self.scratch = (delta, dm);
                self.stats.looked_since_renewal += looked as u64;
                match scan {
                    Scan::Nothing => self.stats.untouched += 1,
                    Scan::Local => self.stats.local += 1,
                    Scan::Full => {}
                }
                let items = run.items;
                if run.invalid() {
                    // Every selected item was tested: the inverted tetrahedra and failing faces are
                    // what a local halving starts from (none on an inconsistent complex).
                    self.at_invalid = (!run.inconsistent).then_some((run.inverted, run.fails));
                    (Check::Invalid, items)
                } else {
                    (run.outcome(), items)
                }
            }
            _ => {
                let all = (0..n_tets as u32).flat_map(|t| (0..5u8).map(move |k| (t, k)));
                let faces_owned = (0..n_tets)
                    .flat_map(|t| (0..4).map(move |k| (t, k)))
                    .filter(|&(t, k)| self.tri.adjacent(t, k).0 >= t)
                    .count();
                let check = self.test(&f, all);
                if matches!(check, Check::Invalid) {
                    // Nothing selected: a local halving finds no inverted tetrahedron to start from.
                    self.at_invalid = Some((Vec::new(), Vec::new()));
                }
                (check, n_tets + faces_owned)
            }
        };
        if self.audit.is_some() {
            let finding = self.audit_finding(&f, &check);
            if let Some(a) = self.audit.as_mut() {
                a.checks += 1;
                if let Some(m) = finding {
                    a.record(m);
                }
            }
        }
        self.stats.checks += 1;
        self.stats.tested += tested as u64;
        self.stats.total += total as u64;
        self.stats.since_renewal += 1;
        self.stats.tested_since_renewal += tested as u64;
        if !matches!(check, Check::Invalid) {
            self.renew_if_due(pos);
        }
        check
    }

    /// The renewal rule, after a check (or a local halving) that left the triangulation Delaunay at
    /// `pos`: when the tests and looks since the last renewal have cost about twice a test of everything,
    /// the certificate is renewed, of the hot nodes' tetrahedra only when they are few.
    fn renew_if_due(&mut self, pos: &[Vec3]) {
        let n_tets = self.tri.tetrahedra().len();
        let total = 3 * n_tets;
        let (lx, ly) = (self.frame.len[0], self.frame.len[1]);
        let ws = &self.wrap_shift;
        let current = |i: usize| -> Vec3 { in_frame(pos[i], ws[i], lx, ly) };
        let renew = match &self.cert {
            Some(c) if c.tol.len() == n_tets => {
                let rent = self.stats.tested_since_renewal
                    + self.stats.looked_since_renewal / LOOKS_PER_TEST;
                rent >= 2 * total as u64 && self.stats.since_renewal >= 4
            }
            _ => true,
        };
        if renew {
            // When the nodes that make the selections look (the hot ones) have few tetrahedra, only
            // theirs are renewed (their references moved to the current positions); else everything.
            let partial = match self.cert.as_mut() {
                Some(c) if c.tol.len() == n_tets => match c.hot_nodes(&self.scratch.0) {
                    Some((hot, slots))
                        if !hot.is_empty() && PARTIAL_SHARE * slots <= 4 * n_tets =>
                    {
                        self.tri.rereference(c, &hot, current).is_some()
                    }
                    _ => false,
                },
                _ => false,
            };
            if partial {
                self.stats.partial_renewals += 1;
                self.reset_rent();
            } else {
                // Steady motion (the usual case in the scenes: a node's path between renewals is
                // nearly straight) keeps going: when the nodes moved, over the last interval between
                // renewals, in about the directions of the interval before (`steadiness`), the new
                // reference is where they will be half an interval ahead at the same velocities, so
                // that the displacements over the next interval reach about half as far. Any
                // reference is sound: a predicate whose sign there is not the Delaunay one is not
                // certified (it is watched).
                let n = pos.len();
                let [last, mut before] = std::mem::take(&mut self.renewed_at);
                let steady = steadiness(n, current, &last, &before) > STEADY;
                // The positions now in the buffer of the positions before last (not a list more in
                // the renewal's transient, the steps' memory peak).
                before.clear();
                before.extend((0..n).map(|i| narrow(current(i))));
                let now = before;
                let reference: Vec<Vec3> = if steady {
                    (0..n)
                        .map(|i| {
                            let (a, b) = (current(i), last[i].map(f64::from));
                            [0, 1, 2].map(|k| a[k] + 0.5 * (a[k] - b[k]))
                        })
                        .collect()
                } else {
                    (0..n).map(current).collect()
                };
                match self.cert.as_mut() {
                    // The certificate of these tetrahedra (the rent rule's case): renewed keeping
                    // what the move of the reference leaves sound.
                    Some(c) if c.tol.len() == n_tets => {
                        self.tri.renew(c, reference);
                        self.stats.renewals += 1;
                        self.reset_rent();
                    }
                    _ => self.renew_certificate(reference),
                }
                self.renewed_at = [now, last];
            }
        }
    }

    /// For the audit: tests every predicate and describes the disagreement with `selected`, the outcome
    /// of the selection's tests, if there is one.
    fn audit_finding(&self, f: &Frame, selected: &Check) -> Option<String> {
        let n_t = self.tri.tetrahedra().len() as u32;
        let all = (0..n_t).flat_map(|t| (0..5u8).map(move |k| (t, k)));
        let full = self.test(f, all);
        let agree = match (selected, &full) {
            (Check::Delaunay, Check::Delaunay) | (Check::Invalid, Check::Invalid) => true,
            (Check::Fails(a), Check::Fails(b)) => a == b,
            _ => false,
        };
        let describe = |c: &Check| match c {
            Check::Delaunay => "Delaunay".to_string(),
            Check::Invalid => "invalid".to_string(),
            Check::Fails(f) => format!("failing faces {f:?}"),
        };
        (!agree).then(|| {
            format!(
                "check {}: the selection found {}, every predicate {}",
                self.stats.checks,
                describe(selected),
                describe(&full)
            )
        })
    }

    /// Counters of the checks made since the connectivity was built.
    pub fn check_stats(&self) -> CheckStats {
        self.stats
    }

    /// The image `(v, o)` of the triangulation as an image of the stored positions; `None` when its
    /// offset does not fit a byte (the nodes wrapped about a hundred times since the build: the check
    /// then fails as on an inconsistent complex, and the general update renames the triangulation).
    #[inline]
    fn stored(ws: &[Shift], im: Image) -> Option<Image> {
        let s = ws[im.0 as usize];
        moved_image(im, [-s[0], -s[1]])
    }

    /// The exact test of predicate `(t, k)` on `f` (`k = 4`: the orientation of `t`, true when
    /// it is positive; else face `k`, true when it is locally Delaunay), `None` on an inconsistent
    /// complex (no vertex across the face).
    fn holds(&self, f: &Frame, t: u32, k: u8) -> Option<bool> {
        let ws = &self.wrap_shift;
        let tu = t as usize;
        let [a, b, c, d] = self.tri.tetrahedra().row(tu);
        let v = [
            Self::stored(ws, a)?,
            Self::stored(ws, b)?,
            Self::stored(ws, c)?,
            Self::stored(ws, d)?,
        ];
        // Robust's convention: orient3d(b, a, c, d) > 0 for a positively oriented tetrahedron.
        let rv = [v[1], v[0], v[2], v[3]];
        if k == 4 {
            return Some(f.orient3d(rv) > 0);
        }
        let far = self.tri.opposite(tu, k as usize)?;
        Some(f.insphere_sos([rv[0], rv[1], rv[2], rv[3], Self::stored(ws, far)?]) <= 0)
    }

    /// The orientation and the four faces of every tetrahedron of `tets`, tested on `f`: the
    /// inverted ones and the failing faces, each named from the smaller of its two tetrahedra (as
    /// [`Connectivity::test`] names them), or `None` on an inconsistent complex.
    fn test_tetrahedra(&self, f: &Frame, tets: &[u32]) -> Option<Tested> {
        let (mut inverted, mut fails) = (Vec::new(), Vec::new());
        for &t in tets {
            if !self.holds(f, t, 4)? {
                inverted.push(t);
            }
        }
        if !inverted.is_empty() {
            return Some((inverted, fails));
        }
        for &t in tets {
            for k in 0..4u8 {
                let (u, sh) = self.tri.adjacent(t as usize, k as usize);
                let owner = if u < t as usize {
                    let back = (t as usize, [-sh[0], -sh[1], -sh[2]]);
                    let j = (0..4).find(|&j| self.tri.adjacent(u, j) == back)?;
                    (u as u32, j as u8)
                } else {
                    (t, k)
                };
                if !self.holds(f, owner.0, owner.1)? {
                    fails.push(owner);
                }
            }
        }
        fails.sort_unstable();
        fails.dedup();
        Some((inverted, fails))
    }

    /// Exact tests on `f` of the predicates `(t, k)` (`k = 4`: orientation of `t`; a face is
    /// tested from the smaller of its two tetrahedra only).
    fn test(&self, f: &Frame, items: impl Iterator<Item = (u32, u8)>) -> Check {
        let mut run = Tests::default();
        for (t, k) in items {
            self.test_item(f, t, k, &mut run);
            if run.invalid() {
                break;
            }
        }
        run.outcome()
    }

    /// One item of [`Connectivity::test`] into `run` (nothing once the complex is found inconsistent;
    /// a face only from the smaller of its two tetrahedra). After an inverted tetrahedron the items are
    /// still tested: the check's streamed selection goes on to every item, which a local halving reads
    /// (`at_invalid`).
    #[inline]
    fn test_item(&self, f: &Frame, t: u32, k: u8, run: &mut Tests) {
        run.items += 1;
        if run.inconsistent || (k != 4 && self.tri.adjacent(t as usize, k as usize).0 < t as usize)
        {
            return;
        }
        match self.holds(f, t, k) {
            Some(true) => {}
            Some(false) if k == 4 => run.inverted.push(t),
            Some(false) => run.fails.push((t, k)),
            None => run.inconsistent = true,
        }
    }

    /// The skin certificate of the last check (diagnostics: how many predicates a check tests).
    pub fn certificate(&self) -> Option<&Certificate> {
        self.cert.as_ref()
    }

    /// The triangulation (of the wrapped positions).
    pub fn triangulation(&self) -> &PeriodicDelaunay {
        &self.tri
    }

    /// Identifies the current [`Connectivity::edges`] and [`Connectivity::surface`]: a value never seen
    /// before in the process whenever they change (a repair, a rebuild, events, a wrap), kept by a clone.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Every edge that does not cross the z gap, canonical, in the stored-position frame.
    pub fn edges(&self) -> &[PeriodicEdge] {
        &self.edges
    }

    /// The epithelial surface `S^E`, each triangle once, oriented with its normal
    /// `(v1 - v0) x (v2 - v0)` pointing away from the stromal side, in the stored-position frame.
    pub fn surface(&self) -> &[PeriodicTriangle] {
        &self.surface
    }

    /// Shift of each stored position relative to the wrapped position the triangulation used.
    pub fn wrap_shifts(&self) -> &[Shift] {
        &self.wrap_shift
    }
}

impl CellsSurface {
    /// The triangulation of the non-ghost nodes of `pos`, `kinds`.
    fn build(pos: &[Vec3], kinds: &[Kind], bbox: PeriodicBox, z_gap: f64) -> Result<CellsSurface> {
        let index: Vec<u32> = (0..kinds.len() as u32)
            .filter(|&i| kinds[i as usize] != Kind::Ghost)
            .collect();
        let cpos: Vec<Vec3> = index.iter().map(|&i| pos[i as usize]).collect();
        let ckinds: Vec<Kind> = index.iter().map(|&i| kinds[i as usize]).collect();
        Ok(CellsSurface {
            conn: Connectivity::build(&cpos, &ckinds, bbox, z_gap)?,
            pos: cpos,
            kinds: ckinds,
            index,
            z_gap,
            rebuilds: 0,
            mapped: Vec::new(),
        })
    }
}

/// `S^E` of a triangulation, in the triangulation's (wrapped) frame: faces with three epithelial vertices
/// and a stromal opposite vertex, deduplicated (a triangle with stromal tetrahedra on both sides is listed
/// once), oriented away from the first stromal tetrahedron found. Faces across the z gap, and faces whose
/// stromal vertex is across it, are never part of it (the ghost layers keep the epithelium away from the
/// gap; such a face would join the sheet's top and bottom through the closure and is skipped; in a
/// triangulation of the cells alone the epithelium's top faces meet the lowest stromal layer that way).
pub fn epithelial_surface(tri: &PeriodicDelaunay, kinds: &[Kind]) -> Vec<PeriodicTriangle> {
    let mut sides = Vec::new();
    for t in 0..tri.tetrahedra().len() {
        surface_sides_of(tri, kinds, t, &mut sides);
    }
    sides.sort_unstable_by(side_order);
    let mut out = Vec::new();
    surface_from_sides(&sides, &mut out);
    out
}

/// One side of a triangle of `S^E`: its key (vertices sorted by (node, offset) after translating the
/// smallest to offset zero), the triangle oriented away from the stromal vertex, and the tetrahedron
/// whose face it is.
type SurfaceSide = ([Image; 3], PeriodicTriangle, u32);

/// The order of [`SurfaceSide`]s: key, then triangle (the smaller of a triangle's two orientations
/// first), then tetrahedron.
fn side_order(a: &SurfaceSide, b: &SurfaceSide) -> std::cmp::Ordering {
    a.0.cmp(&b.0)
        .then_with(|| (a.1.v, a.1.shift).cmp(&(b.1.v, b.1.shift)))
        .then_with(|| a.2.cmp(&b.2))
}

/// `S^E` from its sides in [`side_order`]: each key once, with the smaller triangle (a triangle with
/// stromal tetrahedra on both sides is found twice, once per orientation; keeping the smaller makes the
/// choice independent of the order of the tetrahedra), into `out` (cleared; its room kept).
fn surface_from_sides(sides: &[SurfaceSide], out: &mut Vec<PeriodicTriangle>) {
    out.clear();
    let mut last: Option<&[Image; 3]> = None;
    for s in sides {
        if last != Some(&s.0) {
            out.push(s.1);
            last = Some(&s.0);
        }
    }
}

/// The sides of `S^E` among the four faces of tetrahedron `t` (see [`epithelial_surface`]), into `out`.
fn surface_sides_of(tri: &PeriodicDelaunay, kinds: &[Kind], t: usize, out: &mut Vec<SurfaceSide>) {
    let kind = |im: &Image| kinds[im.0 as usize];
    let v = tri.tetrahedra().row(t);
    if v.iter().filter(|x| kind(x) == Kind::Epithelial).count() < 3 {
        return;
    }
    // (Images are compared as (node, offset): the key order of the symbolic perturbation.)
    for k in 0..4 {
        let vertices = FACE[k].map(|m| v[m]);
        let opposite = v[k];
        if kind(&opposite) != Kind::Stromal || !vertices.iter().all(|v| kind(v) == Kind::Epithelial)
        {
            continue;
        }
        let z0 = vertices[0].1[2];
        if vertices.iter().any(|v| v.1[2] != z0) || opposite.1[2] != z0 {
            continue;
        }
        // The face's normal points at the stromal vertex: reverse it so that it points away, then rotate
        // (keeping the orientation) so that the smallest (node, offset) comes first. The triangle is then
        // the same whichever tetrahedron it was found from, so forces are summed in the same order on a
        // maintained triangulation and on a fresh build of the same positions.
        let mut oriented = [vertices[0], vertices[2], vertices[1]];
        let first = (0..3)
            .min_by(|&i, &j| oriented[i].cmp(&oriented[j]))
            .unwrap_or(0);
        oriented.rotate_left(first);
        let o = oriented[0].1;
        let oriented = oriented.map(|v| (v.0, [v.1[0] - o[0], v.1[1] - o[1], v.1[2] - o[2]]));
        let shift = oriented.map(|v| [i32::from(v.1[0]), i32::from(v.1[1])]);
        let tri = PeriodicTriangle {
            v: oriented.map(|v| v.0),
            shift,
        };
        // Key: vertices sorted by (node, offset) after translating the smallest node to offset zero.
        let mut key = vertices;
        key.sort();
        let base = key[0].1;
        for v in key.iter_mut() {
            v.1 = [v.1[0] - base[0], v.1[1] - base[1], v.1[2] - base[2]];
        }
        out.push((key, tri, t as u32));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{new_lattice, LatticeSize, Model, Params};

    /// The `[8,10,2,1]` lattice with every coordinate perturbed by up to `perturb`, seed 5.
    fn lattice_8_10_2_1(perturb: f64) -> crate::Tissue {
        perturbed_lattice(8, 10, 2, perturb)
    }

    /// The `[nx, ny, nz, 1]` lattice perturbed by `perturb` on each axis, default parameters, seed 5.
    fn perturbed_lattice(nx: u32, ny: u32, nz: u32, perturb: f64) -> crate::Tissue {
        let size = LatticeSize { nx, ny, nz, ng: 1 };
        new_lattice(size, [perturb; 3], Params::default(), 5).unwrap()
    }

    /// Whole renewals predict: under steady motion (every node at its own constant velocity) the
    /// reference of a renewal is where the nodes will be half an interval ahead, so the certificate
    /// lasts longer; the same motion with the prediction withheld (the positions at the last renewal
    /// forgotten before every check) renews at least a fifth more often (29 renewals against 23 in
    /// these 600 steps). Both stay exactly the Delaunay triangulation (audited at every check).
    #[test]
    fn renewals_predict_steady_motion_and_renew_less_often() {
        use rand::{Rng, SeedableRng};
        let t = lattice_8_10_2_1(0.1);
        let (bx, z_gap, kinds) = (t.periodic_box(), t.params().z_gap, t.kinds().to_vec());
        let start = t.positions().to_vec();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let v: Vec<Vec3> = start
            .iter()
            .map(|_| [0, 1, 2].map(|_| rng.random_range(-3e-4..3e-4)))
            .collect();
        let mut renewals = [0u64; 2];
        for (r, predict) in [(0, true), (1, false)] {
            let mut c = Connectivity::build(&start, &kinds, bx, z_gap).unwrap();
            c.set_audit(true);
            for step in 0..600 {
                let pos: Vec<Vec3> = start
                    .iter()
                    .zip(&v)
                    .map(|(p, w)| [0, 1, 2].map(|k| p[k] + w[k] * step as f64))
                    .collect();
                if !predict {
                    c.renewed_at = [Vec::new(), Vec::new()];
                }
                c.refresh(&pos, &kinds).unwrap();
            }
            let a = c.audit().unwrap();
            assert_eq!(a.findings, 0, "{:?}", a.messages);
            renewals[r] = c.check_stats().renewals;
        }
        let [with, without] = renewals;
        assert!(
            with > 2 && 5 * without >= 6 * with,
            "{with} renewals predicting, {without} without"
        );
    }

    /// The self-audit watches without acting, and sees what it is there to see: a certificate made
    /// stale by hand (its reference moved to the new positions, its tolerances not recomputed, as a
    /// forgotten recertification would leave it) spares faces that fail, and the audit records the
    /// disagreement; a correct connectivity through the same moves records none.
    #[test]
    fn the_audit_finds_a_stale_certificate_and_nothing_in_a_correct_one() {
        use rand::{Rng, SeedableRng};
        let t = lattice_8_10_2_1(0.1);
        let (bx, z_gap, kinds) = (t.periodic_box(), t.params().z_gap, t.kinds().to_vec());
        let start = t.positions().to_vec();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let moved: Vec<Vec3> = start
            .iter()
            .map(|p| {
                let q = [0, 1, 2].map(|k| p[k] + rng.random_range(-0.08..0.08));
                if q[0] > 0.1 && q[0] < bx.lx - 0.1 && q[1] > 0.1 && q[1] < bx.ly - 0.1 {
                    q
                } else {
                    *p
                }
            })
            .collect();
        for stale in [false, true] {
            let mut c = Connectivity::build(&start, &kinds, bx, z_gap).unwrap();
            c.set_audit(true);
            c.refresh(&start, &kinds).unwrap();
            assert!(c.cert.is_some());
            if stale {
                let cert = c.cert.as_mut().unwrap();
                for (r, (p, s)) in cert
                    .reference
                    .iter_mut()
                    .zip(moved.iter().zip(&c.wrap_shift))
                {
                    *r = in_frame(*p, *s, bx.lx, bx.ly);
                }
            }
            c.refresh(&moved, &kinds).unwrap();
            let a = c.audit().unwrap();
            assert!(a.checks >= 2 && a.validations >= 2, "{a:?}");
            if stale {
                assert!(
                    a.findings > 0,
                    "the stale certificate went unnoticed: {a:?}"
                );
                assert!(
                    a.messages[0].contains("every predicate failing faces"),
                    "{a:?}"
                );
            } else {
                assert_eq!(a.findings, 0, "{:?}", a.messages);
            }
        }
    }

    /// The maintained connectivity through a scene with turnover, audited at every step: every
    /// certificate selection agrees with testing every predicate, the triangulation validates (exact
    /// Delaunay, stored adjacency) after every refresh and its adjacency after every division and
    /// death, for both triangulations (the deformable renewing tissue uses the cells-only one too, and
    /// repairs by flips about every other step). The adjacency bug of the incremental operations fixed
    /// in e110b4d shows only after deaths reuse slots: a window this short (no death yet) does not
    /// catch it; `insert_and_remove_node_equal_a_fresh_build` does, and so does the same audit over 3 h
    /// of this scene in the release build (`examples/audit_scene`, run by the test command: 3 findings
    /// with the old insertion and removal). This one guards the chain (selection, tests, repairs,
    /// divisions, both triangulations) in every `cargo test`.
    #[test]
    fn an_audited_renewing_tissue_finds_nothing() {
        use crate::scene::file::Scene;
        use crate::scene::run::build_model;
        let text = include_str!("../scenes/renewing.toml");
        let scene = Scene::parse(text, "scenes/renewing.toml").unwrap();
        let v = scene.variant("deformable").unwrap();
        let mut m = build_model(&scene, v, 1).unwrap();
        m.conn.set_audit(true);
        let steps = 1000;
        m.step(steps).unwrap();
        let a = m.conn.audit().unwrap();
        let ev = m.events();
        assert!(
            m.conn.cell_triangulation(),
            "the scene's cells-only triangulation is off"
        );
        assert!(
            ev.divisions + ev.apoptotic_removals > 0 && ev.repairs > 0,
            "no turnover or repair to audit: {ev:?}"
        );
        assert!(a.checks >= 2 * steps && a.validations >= 2 * steps, "{a:?}");
        assert_eq!(a.findings, 0, "{:?}", a.messages);
    }

    /// The merge of the edge lists equals sorting their concatenation, sorted or not on input.
    #[test]
    fn merged_edge_lists_equal_the_sorted_concatenation() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut edge = || PeriodicEdge {
            i: rng.random_range(0..20),
            j: rng.random_range(20..40),
            shift: [rng.random_range(-1..2), rng.random_range(-1..2)],
        };
        for sorted in [true, false] {
            let mut a: Vec<PeriodicEdge> = (0..50).map(|_| edge()).collect();
            let mut b: Vec<PeriodicEdge> = (0..30).map(|_| edge()).collect();
            if sorted {
                a.sort_unstable();
                b.sort_unstable();
            }
            let mut want = [a.clone(), b.clone()].concat();
            want.sort_unstable();
            merge_sorted_into(&mut a, &mut b);
            assert_eq!(a, want);
        }
    }

    /// The surface a repair patches (the sides of the tetrahedra it changed recomputed, the others
    /// kept) is the surface recomputed from every tetrahedron, triangle for triangle and in order.
    #[test]
    fn surface_patched_after_repairs_equals_the_surface_recomputed() {
        let t = lattice_8_10_2_1(0.25);
        let mut m = Model::new(t).unwrap();
        let mut changed = 0;
        for step in 0..150 {
            let before = m.connectivity().tri_surface.clone();
            m.step(1).unwrap();
            let c = m.connectivity();
            let fresh = epithelial_surface(&c.tri, m.tissue().kinds());
            assert!(!fresh.is_empty());
            assert!(c.tri_surface == fresh, "step {step}: patched S^E differs");
            changed += (c.tri_surface != before) as u32;
        }
        assert!(m.events().repairs > 0 && m.events().rebuilds == 0);
        assert!(changed > 0, "no repair changed S^E: the test shows nothing");
    }

    /// The spatial order of the tetrahedra (what a build or rebuild of at least `SPATIAL_ORDER_TETS`
    /// tetrahedra is given) changes nothing but their order: the same tetrahedra, a valid stored
    /// adjacency, and, refreshed through the same moves (the jiggles and 0.45 CD jumps of
    /// `halved_moves`: flip repairs, halved moves, renewals), the same edges and `S^E` as the build's
    /// order, step after step. And it is spatial: on `[12,14,3,1]` at least half of the neighbours
    /// across a face are stored within 64 places (0.29 of them in the build's order, 0.63 in this one).
    #[test]
    fn the_spatial_order_of_the_tetrahedra_changes_nothing_but_their_order() {
        use rand::SeedableRng;
        let t = perturbed_lattice(12, 14, 3, 0.1);
        let (bx, z_gap, kinds) = (t.periodic_box(), t.params().z_gap, t.kinds().to_vec());
        let mut pos = t.positions().to_vec();
        let mut built = Connectivity::build(&pos, &kinds, bx, z_gap).unwrap();
        assert!(
            built.tri.tetrahedra().len() < SPATIAL_ORDER_TETS,
            "the build orders it already"
        );
        built.local_halving_tets = 0;
        let mut ordered = built.clone();
        ordered.tri.order_spatially();
        ordered.resurface(&kinds, None);
        let near = |c: &Connectivity| stored_near(&c.tri);
        assert!(near(&built) < 0.4, "{}", near(&built));
        assert!(near(&ordered) >= 0.5, "{}", near(&ordered));
        let sorted = |c: &Connectivity| {
            let mut v = c.tri.tetrahedra().to_vec();
            v.sort_unstable();
            v
        };
        assert!(sorted(&built) == sorted(&ordered));
        ordered.tri.validate_adjacency().unwrap();
        assert!(built.surface() == ordered.surface() && built.edges() == ordered.edges());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut repaired = 0;
        for step in 0..60 {
            test_moves(&mut pos, bx, step % 2 == 0, &mut rng);
            let a = built.refresh(&pos, &kinds).unwrap();
            let b = ordered.refresh(&pos, &kinds).unwrap();
            repaired += matches!(a, UpdateOutcome::Repaired { .. }) as u32;
            assert_eq!(
                std::mem::discriminant(&a),
                std::mem::discriminant(&b),
                "step {step}: {a:?} against {b:?}"
            );
            assert!(
                built.edges() == ordered.edges(),
                "step {step}: edges differ"
            );
            assert!(
                built.surface() == ordered.surface(),
                "step {step}: S^E differs"
            );
        }
        ordered.tri.validate(ordered.tri.positions()).unwrap();
        assert!(repaired > 10, "{repaired} repairs: the moves test nothing");
        assert!(
            ordered.check_stats().halved > 0,
            "{:?}",
            ordered.check_stats()
        );
    }

    /// The share of the neighbours across a face stored within 64 places of a tetrahedron.
    fn stored_near(tri: &PeriodicDelaunay) -> f64 {
        let m = tri.tetrahedra().len();
        let within = (0..m)
            .flat_map(|t| (0..4).map(move |k| (t, k)))
            .filter(|&(t, k)| tri.adjacent(t, k).0.abs_diff(t) <= 64)
            .count();
        within as f64 / (4 * m) as f64
    }

    /// A build of at least `SPATIAL_ORDER_TETS` tetrahedra is in the spatial order (a `[32,36,3,1]`
    /// sheet: 63% of the neighbours across a face within 64 places, against 22% in the order the
    /// triangulation is built in).
    #[test]
    fn large_builds_are_in_spatial_order() {
        let t = perturbed_lattice(32, 36, 3, 0.1);
        let c = Connectivity::build(t.positions(), t.kinds(), t.periodic_box(), t.params().z_gap)
            .unwrap();
        assert!(c.tri.tetrahedra().len() >= SPATIAL_ORDER_TETS);
        let raw = PeriodicDelaunay::build_with(
            c.tri.positions(),
            t.periodic_box(),
            &Options {
                gap: t.params().z_gap,
                lz: None,
            },
        )
        .unwrap();
        let (ordered, built) = (stored_near(&c.tri), stored_near(&raw));
        assert!(ordered >= 0.5 && built < 0.4, "{ordered} against {built}");
    }

    /// A move that would leave a tetrahedron inverted is made in halves in place (checked and repaired
    /// at the midpoint, then at the end, recursively; locally, only the inverting tetrahedra's vertices
    /// half-way first, where that applies), not by the general update: every step below
    /// moves three nodes 0.45 CD at once (and every node a little), and the result is, step after step,
    /// the connectivity a fresh build with the same z period gives. The certificate's selections that
    /// look only at the moved nodes' tetrahedra, and those that look at none, are made too.
    #[test]
    fn moves_that_would_invert_a_tetrahedron_are_made_in_halves_in_place() {
        // The global form alone (this triangulation is below `LOCAL_HALVING_TETS`), then the local
        // form first wherever it applies.
        let global = halved_moves(LOCAL_HALVING_TETS);
        assert_eq!(global.local_halved, 0, "{global:?}");
        let local = halved_moves(0);
        assert!(local.local_halved > 0, "{local:?}");
        // The local form saves full checks.
        assert!(local.checks < global.checks, "{local:?} against {global:?}");
    }

    /// The moves of `moves_that_would_invert_a_tetrahedron_are_made_in_halves_in_place`, with the local
    /// halving from `local_halving_tets` tetrahedra on; the connectivity's counters at the end.
    /// The moves of the maintained-connectivity tests: every node jiggled by up to 2e-3 CD on each
    /// axis (`few` false), or three random nodes moved 0.45 CD each (`few` true); a move that would
    /// take a node within 0.2 CD of the box's x or y sides is left out.
    fn test_moves(pos: &mut [Vec3], bx: PeriodicBox, few: bool, rng: &mut impl rand::Rng) {
        let inside =
            |p: &Vec3| p[0] > 0.2 && p[0] < bx.lx - 0.2 && p[1] > 0.2 && p[1] < bx.ly - 0.2;
        if few {
            for _ in 0..3 {
                let i = rng.random_range(0..pos.len());
                let d: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-3);
                let q = [0, 1, 2].map(|k| pos[i][k] + 0.45 * d[k] / norm);
                if inside(&q) {
                    pos[i] = q;
                }
            }
        } else {
            for p in pos.iter_mut() {
                let q = [0, 1, 2].map(|k| p[k] + rng.random_range(-2e-3..2e-3));
                if inside(&q) {
                    *p = q;
                }
            }
        }
    }

    /// Images are stored with a byte per offset (at most `OFFSET_BOUND`, 63, in absolute value): when
    /// the nodes go round the box more times than that (here every node, one period in x per step,
    /// 80 times: a translation), the check cannot name their images, the refresh falls back to the
    /// general update, which renames the triangulation to the wrapped positions (wrap shifts back to
    /// 0), and the connectivity stays, step after step, what a fresh build gives.
    #[test]
    fn nodes_that_go_round_the_box_many_times_keep_a_correct_connectivity() {
        let t = lattice_8_10_2_1(0.1);
        let (bx, z_gap, kinds) = (t.periodic_box(), t.params().z_gap, t.kinds().to_vec());
        let pos = t.positions().to_vec();
        let mut c = Connectivity::build(&pos, &kinds, bx, z_gap).unwrap();
        let lz = c.triangulation().lz();
        let fresh = Connectivity::build_with_period(&pos, &kinds, bx, z_gap, Some(lz)).unwrap();
        let sorted = |e: &[PeriodicEdge]| {
            let mut e = e.to_vec();
            e.sort();
            e
        };
        let mut renamed = Vec::new();
        for step in 0..80 {
            // Every node moved by +lx and wrapped back: the same stored positions, one more wrap.
            c.apply_wraps(&vec![[1, 0]; pos.len()]);
            c.refresh(&pos, &kinds).unwrap();
            let w = c.wrap_shift[0][0];
            assert!(c.wrap_shift.iter().all(|s| *s == [w, 0]), "step {step}");
            if w == 0 {
                renamed.push(step);
            }
            assert_eq!(sorted(fresh.edges()), sorted(c.edges()), "step {step}");
            assert_eq!(fresh.surface().len(), c.surface().len(), "step {step}");
        }
        // Kept in place while the offsets fit (wrap shifts down to -63), renamed at the 64th wrap.
        assert_eq!(
            renamed,
            vec![63],
            "wrap shifts back to 0 at steps {renamed:?}"
        );
    }

    /// Wraps of some nodes only (`apply_wraps_of`, what a step lists), with the cells-only
    /// triangulation on: the same edges and `S^E` as the dense form (`apply_wraps`) and, up to order,
    /// as a fresh build at the wrapped positions, and the refresh after them keeps it so.
    #[test]
    fn the_wraps_of_a_few_nodes_equal_a_fresh_build_with_cells() {
        let t = lattice_8_10_2_1(0.1);
        let (bx, z_gap, kinds) = (t.periodic_box(), t.params().z_gap, t.kinds().to_vec());
        let inside = t.positions().to_vec();
        // Nodes 3, 17 (a cell or a ghost alike) and every tenth one start a period to the right (x in
        // [lx, 2 lx)) or above (y): their wraps bring them into the box.
        let moved: Vec<(u32, Shift)> = (0..inside.len() as u32)
            .filter(|&k| k == 3 || k == 17 || k % 10 == 0)
            .map(|k| (k, if k % 20 == 0 { [0, 1] } else { [1, 0] }))
            .collect();
        let mut outside = inside.clone();
        for &(k, s) in &moved {
            let p = &mut outside[k as usize];
            p[0] += s[0] as f64 * bx.lx;
            p[1] += s[1] as f64 * bx.ly;
        }
        let mut sparse = Connectivity::build(&outside, &kinds, bx, z_gap).unwrap();
        sparse
            .set_cell_triangulation(true, &outside, &kinds, z_gap)
            .unwrap();
        let mut dense = sparse.clone();
        sparse.apply_wraps_of(&moved);
        let mut all = vec![[0, 0]; inside.len()];
        for &(k, s) in &moved {
            all[k as usize] = s;
        }
        dense.apply_wraps(&all);
        assert!(sparse.edges() == dense.edges() && sparse.surface() == dense.surface());
        assert_eq!(sparse.wrap_shift, dense.wrap_shift);
        let mut fresh = Connectivity::build(&inside, &kinds, bx, z_gap).unwrap();
        fresh
            .set_cell_triangulation(true, &inside, &kinds, z_gap)
            .unwrap();
        let sorted = |e: &[PeriodicEdge]| {
            let mut e = e.to_vec();
            e.sort();
            e
        };
        assert_eq!(sorted(fresh.edges()), sorted(sparse.edges()));
        assert_eq!(fresh.surface().len(), sparse.surface().len());
        sparse.refresh(&inside, &kinds).unwrap();
        assert_eq!(sorted(fresh.edges()), sorted(sparse.edges()));
    }

    fn halved_moves(local_halving_tets: usize) -> CheckStats {
        use rand::SeedableRng;
        let t = lattice_8_10_2_1(0.1);
        let (bx, z_gap, kinds) = (t.periodic_box(), t.params().z_gap, t.kinds().to_vec());
        let mut pos = t.positions().to_vec();
        let mut c = Connectivity::build(&pos, &kinds, bx, z_gap).unwrap();
        c.local_halving_tets = local_halving_tets;
        let lz = c.triangulation().lz();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut halved_steps, mut rebuilt) = (0, 0);
        for step in 0..120 {
            // Every other step only a few nodes move, by 0.45 CD; on the others everything jiggles,
            // but for seven steps in twenty, when nothing moves (checks then renew the certificate
            // in time for a later one to find every node within its tolerances; with four, the
            // tolerances a renewal keeps at `KEEP_SHARE = 0.5`, lowered by up to half, left no check
            // untouched).
            let still = step % 20 >= 13;
            let few = step % 2 == 0 && !still;
            if !still {
                test_moves(&mut pos, bx, few, &mut rng);
            }
            let before = c.check_stats().halved;
            if let UpdateOutcome::Rebuilt(_) = c.refresh(&pos, &kinds).unwrap() {
                rebuilt += 1;
            }
            halved_steps += (c.check_stats().halved > before) as usize;
            let fresh = Connectivity::build_with_period(&pos, &kinds, bx, z_gap, Some(lz)).unwrap();
            let sorted = |e: &[PeriodicEdge]| {
                let mut e = e.to_vec();
                e.sort();
                e
            };
            assert_eq!(sorted(fresh.edges()), sorted(c.edges()), "step {step}");
            assert_eq!(fresh.surface().len(), c.surface().len(), "step {step}");
        }
        let s = c.check_stats();
        eprintln!("{halved_steps} steps halved, {rebuilt} rebuilt; {s:?}");
        assert!(halved_steps >= 10, "{halved_steps} steps made in halves");
        assert_eq!(rebuilt, 0, "moves fell back to the general update");
        assert!(
            s.local > 0 && s.untouched > 0 && s.untouched + s.local < s.checks,
            "{s:?}"
        );
        s
    }
}
