//! The tissue: nodes (structure of arrays), the periodic box, the parameters, time and the random stream.
//!
//! A `Tissue` owns what a C caller's `epi_tissue` handle holds. Every mutating method validates all of its
//! input before it changes anything, so a failed call leaves the tissue exactly as it was.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::geometry::{PeriodicBox, Vec3};
use crate::params::Params;

/// What a node is. The discriminants are the C ABI's `EPI_GHOST`, `EPI_STROMAL`, `EPI_EPITHELIAL`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    Ghost = 0,
    Stromal = 1,
    Epithelial = 2,
}

impl Kind {
    /// The kind with C code `code`, or an error naming `arg` and the index.
    pub fn from_code(code: i32, arg: &str, index: usize) -> Result<Kind> {
        match code {
            0 => Ok(Kind::Ghost),
            1 => Ok(Kind::Stromal),
            2 => Ok(Kind::Epithelial),
            _ => Err(Error::invalid(format!(
                "`{arg}[{index}]` = {code} is not a node kind (0 ghost, 1 stromal, 2 epithelial)"
            ))),
        }
    }

    /// Whether this node is a cell (not a ghost).
    #[inline]
    pub fn is_cell(self) -> bool {
        self != Kind::Ghost
    }
}

/// The state of a cell (meaningful for epithelial cells; stromal cells and ghosts stay `Differentiated`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CellState {
    /// Cycling: divides when its age reaches its cycle duration.
    Proliferative = 0,
    /// Not cycling (its cycle pauses).
    Differentiated = 1,
    /// Dying: shrinks away from its epithelial neighbours and is removed `apoptosis_duration` after onset.
    Apoptotic = 2,
}

/// Marks "no sister" in [`Tissue::sisters`].
pub const NO_SISTER: u64 = u64::MAX;

/// A simulated tissue: the node arrays (structure of arrays, one entry per node in the current order).
#[derive(Clone, Debug)]
pub struct Tissue {
    params: Params,
    bbox: PeriodicBox,
    time: f64,
    pos: Vec<Vec3>,
    kind: Vec<Kind>,
    id: Vec<u64>,
    next_id: u64,
    /// Steps taken; `time = steps * dt`.
    steps: u64,
    state: Vec<CellState>,
    /// Age since birth (h).
    age: Vec<f64>,
    /// Time at which apoptosis began (h; meaningful only for `Apoptotic` cells).
    apoptosis_start: Vec<f64>,
    /// Id of the other daughter of the division that made this cell, or `NO_SISTER`.
    sister: Vec<u64>,
    /// Cell-cycle duration `T ~ U(cycle_min, cycle_max)` (h), drawn once per epithelial cell at birth.
    cycle: Vec<f64>,
    /// Time spent cycling (h): advances only while the cell is `Proliferative`; division at `cycle`.
    progress: Vec<f64>,
    rng: ChaCha8Rng,
}

/// A cell-cycle duration `T ~ U(cycle_min, cycle_max)` (the bounds may coincide).
pub fn draw_cycle(rng: &mut ChaCha8Rng, p: &Params) -> f64 {
    if p.cycle_max > p.cycle_min {
        rng.random_range(p.cycle_min..p.cycle_max)
    } else {
        p.cycle_min
    }
}

/// A new node made by a division: where it goes and what it inherits.
#[derive(Clone, Copy, Debug)]
pub struct Daughter {
    pub pos: Vec3,
    pub state: CellState,
    pub cycle: f64,
}

/// Every field of a tissue, as plain data (checkpoints).
#[derive(Clone, Debug, PartialEq)]
pub struct TissueState {
    pub params: Params,
    pub bbox: PeriodicBox,
    pub steps: u64,
    pub time: f64,
    pub pos: Vec<Vec3>,
    pub kind: Vec<Kind>,
    pub id: Vec<u64>,
    pub next_id: u64,
    pub state: Vec<CellState>,
    pub age: Vec<f64>,
    pub apoptosis_start: Vec<f64>,
    pub sister: Vec<u64>,
    pub cycle: Vec<f64>,
    pub progress: Vec<f64>,
    pub rng_seed: [u8; 32],
    pub rng_stream: u64,
    pub rng_word_pos: u128,
}

/// Checks that every coordinate is finite and that `(x, y)` lies in the box; names `arg`, the node and the value.
pub(crate) fn check_positions(
    pos: &[Vec3],
    bbox: &PeriodicBox,
    arg: &str,
    in_box: bool,
) -> Result<()> {
    for (i, p) in pos.iter().enumerate() {
        for (d, &v) in p.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::invalid(format!(
                    "`{arg}[{}]` (node {i}, {}) = {v} is not finite",
                    3 * i + d,
                    ["x", "y", "z"][d]
                )));
            }
        }
        if in_box && !bbox.contains(*p) {
            return Err(Error::invalid(format!(
                "node {i} at ({}, {}, {}) of `{arg}` lies outside the periodic box [0, {}) x [0, {})",
                p[0], p[1], p[2], bbox.lx, bbox.ly
            )));
        }
    }
    Ok(())
}

/// Nodes may lie at most this many box lengths outside the box in x and y (`epi_tissue_set_positions` does
/// not wrap): periodic image shifts are 32-bit integers, and sums of three of them must not overflow.
pub(crate) const MAX_BOXES_AWAY: f64 = 1_048_576.0; // 2^20

/// The deepest periodic image margin, in shorter box lengths, that a connectivity build is allowed: the
/// exact triangulation copies each node into the margin `z_gap / 2 + s` around the box (`s` the mean node
/// spacing over the box and the nodes' z range closed by `z_gap`), so a box far narrower than that margin
/// (a tiny box, or nodes spread over a huge z range) would need an unbounded number of images. The
/// project's tissues need 0.3 (the paper's lattice) to 2.6 (a one-column lattice).
pub(crate) const MAX_MARGIN_BOXES: f64 = 4.0;

/// The largest |z| of a node when a connectivity is built (the exact predicates' range).
pub(crate) const MAX_Z: f64 = 1e50;

/// Checks that a connectivity can be built for `pos` in `bbox` (see [`MAX_BOXES_AWAY`] and
/// [`MAX_MARGIN_BOXES`]); `arg` names the positions in messages.
pub(crate) fn check_extent(pos: &[Vec3], bbox: &PeriodicBox, z_gap: f64, arg: &str) -> Result<()> {
    // One pass without divisions first (twice a step: 2% of the relaxation scene's instructions in three
    // passes with two divisions a node): `|x| <= 2^20 (1 - 2^-40) lx` implies the test of
    // `check_boxes_away` (`2^20 lx` is exact and the quotient's rounding moves it by under 2^-52 of
    // itself), and the z tests are the same comparisons; a node that fails the quick test is judged
    // by the exact passes below, which also name it.
    let (qx, qy) = (
        MAX_BOXES_AWAY * (1.0 - 1.0 / 1_099_511_627_776.0) * bbox.lx,
        MAX_BOXES_AWAY * (1.0 - 1.0 / 1_099_511_627_776.0) * bbox.ly,
    );
    let (mut zmin, mut zmax, mut quick) = (f64::INFINITY, f64::NEG_INFINITY, true);
    for p in pos {
        // Without short circuits (one branch-free pass; a NaN fails the quick test).
        quick &= (p[0].abs() <= qx) & (p[1].abs() <= qy) & (p[2].abs() <= MAX_Z);
        zmin = if p[2] < zmin { p[2] } else { zmin };
        zmax = if p[2] > zmax { p[2] } else { zmax };
    }
    if quick {
        return check_depth(pos.len(), bbox, z_gap, zmin, zmax, arg);
    }
    check_boxes_away(pos, bbox, arg)?;
    if let Some((i, p)) = pos
        .iter()
        .enumerate()
        .find(|(_, p)| p[2].is_nan() || p[2].abs() > MAX_Z)
    {
        return Err(Error::Geometry(format!(
            "node {i} of `{arg}` at z = {:?} lies outside |z| <= 1e50, the range of the exact triangulation",
            p[2]
        )));
    }
    let (zmin, zmax) = pos
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[2]), b.max(p[2]))
        });
    check_depth(pos.len(), bbox, z_gap, zmin, zmax, arg)
}

/// The depth part of [`check_extent`], for `n` nodes spread over `[zmin, zmax]` in z.
fn check_depth(
    n: usize,
    bbox: &PeriodicBox,
    z_gap: f64,
    zmin: f64,
    zmax: f64,
    arg: &str,
) -> Result<()> {
    let lz = zmax - zmin + z_gap;
    let spacing = (bbox.lx * bbox.ly * lz / n.max(1) as f64).cbrt();
    let depth = (0.5 * z_gap + spacing) / bbox.lx.min(bbox.ly);
    if depth.is_nan() || depth > MAX_MARGIN_BOXES {
        return Err(Error::Geometry(format!(
            "box too small for the nodes: a {} x {} box with `{arg}` spread over z in [{zmin}, {zmax}] \
             (z_gap {z_gap}) needs periodic images {depth:.3e} box lengths deep, at most {MAX_MARGIN_BOXES}: \
             widen the box or bring the nodes closer in z",
            bbox.lx, bbox.ly
        )));
    }
    Ok(())
}

/// The x and y part of [`check_extent`]: every node within [`MAX_BOXES_AWAY`] box lengths of the box.
pub(crate) fn check_boxes_away(pos: &[Vec3], bbox: &PeriodicBox, arg: &str) -> Result<()> {
    for (i, p) in pos.iter().enumerate() {
        if !((p[0] / bbox.lx).abs() <= MAX_BOXES_AWAY && (p[1] / bbox.ly).abs() <= MAX_BOXES_AWAY) {
            return Err(Error::invalid(format!(
                "node {i} at ({:?}, {:?}, {:?}) of `{arg}` lies more than 2^20 box lengths outside the \
                 periodic box [0, {}) x [0, {})",
                p[0], p[1], p[2], bbox.lx, bbox.ly
            )));
        }
    }
    Ok(())
}

/// Checks a box length: finite and positive.
pub(crate) fn check_box(lx: f64, ly: f64) -> Result<PeriodicBox> {
    for (name, v) in [("box_x", lx), ("box_y", ly)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "`{name}` = {v} must be finite and > 0"
            )));
        }
    }
    Ok(PeriodicBox::new(lx, ly))
}

impl Tissue {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        p.vec("pos", &self.pos);
        p.vec("kind", &self.kind);
        p.vec("id", &self.id);
        p.vec("state", &self.state);
        p.vec("age", &self.age);
        p.vec("apoptosis_start", &self.apoptosis_start);
        p.vec("sister", &self.sister);
        p.vec("cycle", &self.cycle);
        p.vec("progress", &self.progress);
    }

    /// A tissue of arbitrary nodes: `pos` inside the box `[0, lx) x [0, ly)` (z free), one kind each.
    /// Ids are the indices `0..n`. `seed` starts the tissue's random stream (ChaCha8).
    pub fn new(
        pos: Vec<Vec3>,
        kind: Vec<Kind>,
        bbox: PeriodicBox,
        params: Params,
        seed: u64,
    ) -> Result<Tissue> {
        params.validate()?;
        check_box(bbox.lx, bbox.ly)?;
        if pos.is_empty() {
            return Err(Error::invalid("`n` = 0: a tissue needs at least one node"));
        }
        if pos.len() != kind.len() {
            return Err(Error::invalid(format!(
                "{} positions but {} kinds",
                pos.len(),
                kind.len()
            )));
        }
        check_positions(&pos, &bbox, "xyz", true)?;
        let n = pos.len() as u64;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Epithelial cells draw their cycle duration, and a uniform initial position in it, in node order.
        let mut cycle = vec![0.0; n as usize];
        let mut progress = vec![0.0; n as usize];
        for i in 0..n as usize {
            if kind[i] == Kind::Epithelial {
                cycle[i] = draw_cycle(&mut rng, &params);
                progress[i] = rng.random_range(0.0..1.0) * cycle[i];
            }
        }
        Ok(Tissue {
            params,
            bbox,
            time: 0.0,
            pos,
            kind,
            id: (0..n).collect(),
            next_id: n,
            steps: 0,
            state: vec![CellState::Differentiated; n as usize],
            // Initial ages: the time already spent in the current cycle.
            age: progress.clone(),
            apoptosis_start: vec![0.0; n as usize],
            sister: vec![NO_SISTER; n as usize],
            cycle,
            progress,
            rng,
        })
    }

    /// Number of nodes, ghosts included.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// Whether the tissue has no nodes (never true for a constructed tissue).
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn periodic_box(&self) -> PeriodicBox {
        self.bbox
    }
    pub fn positions(&self) -> &[Vec3] {
        &self.pos
    }
    pub fn kinds(&self) -> &[Kind] {
        &self.kind
    }
    /// Stable ids, in the current node order.
    pub fn ids(&self) -> &[u64] {
        &self.id
    }
    /// Cell states.
    pub fn states(&self) -> &[CellState] {
        &self.state
    }
    /// Ages since birth (h).
    pub fn ages(&self) -> &[f64] {
        &self.age
    }
    /// Onset times of apoptosis (h), read for `Apoptotic` cells only.
    pub fn apoptosis_start(&self) -> &[f64] {
        &self.apoptosis_start
    }
    /// Sister ids (`NO_SISTER` if none).
    pub fn sisters(&self) -> &[u64] {
        &self.sister
    }
    /// Whether an edge at node `i` can have a rest length other than `rest_length`: `i` is apoptotic,
    /// or has a sister and is still within the growth time (the sister rule reads an edge's first end's
    /// age, and sisters have one age).
    pub fn has_special_rest_length(&self, i: usize) -> bool {
        self.state[i] == CellState::Apoptotic
            || (self.sister[i] != NO_SISTER && self.age[i] < self.params.growth_time)
    }
    /// Whether any edge can have a rest length other than `rest_length` (some node's
    /// [`Tissue::has_special_rest_length`]). When false the force evaluation skips the per-edge rules.
    pub fn has_special_rest_lengths(&self) -> bool {
        (0..self.len()).any(|i| self.has_special_rest_length(i))
    }
    /// Cell-cycle durations (h).
    pub fn cycles(&self) -> &[f64] {
        &self.cycle
    }
    /// Time spent cycling (h).
    pub fn progress(&self) -> &[f64] {
        &self.progress
    }
    /// Positions, mutable, for the integrator (which keeps them finite).
    pub(crate) fn positions_mut(&mut self) -> &mut [Vec3] {
        &mut self.pos
    }
    /// Sets the state of node `i`; entering `Apoptotic` records the onset time.
    pub fn set_state(&mut self, i: usize, s: CellState) {
        if s == CellState::Apoptotic && self.state[i] != CellState::Apoptotic {
            self.apoptosis_start[i] = self.time;
        }
        self.state[i] = s;
    }
    /// Advances time by `dt`: every age grows, the cycle of proliferative cells advances.
    pub(crate) fn advance(&mut self, dt: f64, steps: u64) {
        for a in self.age.iter_mut() {
            *a += dt;
        }
        for (p, s) in self.progress.iter_mut().zip(&self.state) {
            if *s == CellState::Proliferative {
                *p += dt;
            }
        }
        self.steps += steps;
        // Time as (steps taken) * dt, so that it never accumulates rounding and events stay on the grid.
        self.time = self.steps as f64 * dt;
    }
    /// Steps taken since creation.
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Removes the nodes with `remove[i]`, keeping the order of the rest.
    pub(crate) fn remove_nodes(&mut self, remove: &[bool]) {
        fn retain<T>(v: &mut Vec<T>, remove: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                !remove[k - 1]
            });
        }
        retain(&mut self.pos, remove);
        retain(&mut self.kind, remove);
        retain(&mut self.id, remove);
        retain(&mut self.state, remove);
        retain(&mut self.age, remove);
        retain(&mut self.apoptosis_start, remove);
        retain(&mut self.sister, remove);
        retain(&mut self.cycle, remove);
        retain(&mut self.progress, remove);
    }
    /// Replaces epithelial cell `parent` by two sisters: `a` takes its index, `b` is appended. Both get new
    /// ids, age 0 and no cycle progress.
    pub(crate) fn divide(&mut self, parent: usize, a: Daughter, b: Daughter) {
        let (ia, ib) = (self.next_id, self.next_id + 1);
        self.next_id += 2;
        let kind = self.kind[parent];
        self.pos[parent] = a.pos;
        self.id[parent] = ia;
        self.state[parent] = a.state;
        self.age[parent] = 0.0;
        self.sister[parent] = ib;
        self.cycle[parent] = a.cycle;
        self.progress[parent] = 0.0;
        self.pos.push(b.pos);
        self.kind.push(kind);
        self.id.push(ib);
        self.state.push(b.state);
        self.age.push(0.0);
        self.apoptosis_start.push(0.0);
        self.sister.push(ia);
        self.cycle.push(b.cycle);
        self.progress.push(0.0);
    }
    /// The next id a new node will receive.
    pub fn next_id(&self) -> u64 {
        self.next_id
    }
    /// The tissue's random stream (all randomness of a run draws from it, so a seed fixes the run).
    pub fn rng_mut(&mut self) -> &mut ChaCha8Rng {
        &mut self.rng
    }

    /// Moves the nodes to `pos` as given: no wrapping, no re-triangulation (finite differences need both).
    /// Every coordinate must be finite; on error nothing changes.
    pub fn set_positions(&mut self, pos: &[Vec3]) -> Result<()> {
        if pos.len() != self.pos.len() {
            return Err(Error::invalid(format!(
                "`len` = {} but the tissue has {} nodes ({} doubles)",
                3 * pos.len(),
                self.pos.len(),
                3 * self.pos.len()
            )));
        }
        check_positions(pos, &self.bbox, "xyz", false)?;
        check_boxes_away(pos, &self.bbox, "xyz")?;
        self.pos.copy_from_slice(pos);
        Ok(())
    }

    /// Every field, as plain data.
    pub fn to_state(&self) -> TissueState {
        TissueState {
            params: self.params,
            bbox: self.bbox,
            steps: self.steps,
            time: self.time,
            pos: self.pos.clone(),
            kind: self.kind.clone(),
            id: self.id.clone(),
            next_id: self.next_id,
            state: self.state.clone(),
            age: self.age.clone(),
            apoptosis_start: self.apoptosis_start.clone(),
            sister: self.sister.clone(),
            cycle: self.cycle.clone(),
            progress: self.progress.clone(),
            rng_seed: self.rng.get_seed(),
            rng_stream: self.rng.get_stream(),
            rng_word_pos: self.rng.get_word_pos(),
        }
    }

    /// A tissue from plain data, checked: lengths agree, positions finite and in the box, parameters valid.
    pub fn from_state(s: TissueState) -> Result<Tissue> {
        s.params.validate()?;
        check_box(s.bbox.lx, s.bbox.ly)?;
        let n = s.pos.len();
        let lens = [
            s.kind.len(),
            s.id.len(),
            s.state.len(),
            s.age.len(),
            s.apoptosis_start.len(),
            s.sister.len(),
            s.cycle.len(),
            s.progress.len(),
        ];
        if n == 0 || lens.iter().any(|&l| l != n) {
            return Err(Error::invalid(format!(
                "tissue state arrays disagree in length: {n} positions, {lens:?}"
            )));
        }
        check_positions(&s.pos, &s.bbox, "positions", true)?;
        let mut rng = ChaCha8Rng::from_seed(s.rng_seed);
        rng.set_stream(s.rng_stream);
        rng.set_word_pos(s.rng_word_pos);
        Ok(Tissue {
            params: s.params,
            bbox: s.bbox,
            time: s.time,
            pos: s.pos,
            kind: s.kind,
            id: s.id,
            next_id: s.next_id,
            steps: s.steps,
            state: s.state,
            age: s.age,
            apoptosis_start: s.apoptosis_start,
            sister: s.sister,
            cycle: s.cycle,
            progress: s.progress,
            rng,
        })
    }

    /// Counts of nodes by kind: `[ghost, stromal, epithelial]`.
    pub fn count_by_kind(&self) -> [usize; 3] {
        let mut c = [0; 3];
        for &k in &self.kind {
            c[k as usize] += 1;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`check_extent`]'s exact passes alone (what it did before its quick pass).
    fn check_extent_exact(pos: &[Vec3], bbox: &PeriodicBox, z_gap: f64) -> Result<()> {
        check_boxes_away(pos, bbox, "p")?;
        if let Some((i, p)) = pos
            .iter()
            .enumerate()
            .find(|(_, p)| p[2].is_nan() || p[2].abs() > MAX_Z)
        {
            return Err(Error::Geometry(format!("node {i} at z = {:?}", p[2])));
        }
        let (zmin, zmax) = pos
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[2]), b.max(p[2]))
            });
        check_depth(pos.len(), bbox, z_gap, zmin, zmax, "p")
    }

    /// The quick pass changes no answer: on nodes near every bound (x and y a few ulps either side of
    /// `2^20` box lengths, z near `1e50`, NaN and infinite coordinates, a spread in z that makes the box
    /// too small) `check_extent` accepts exactly what its exact passes accept, and names the same node
    /// when it refuses.
    #[test]
    fn quick_extent_pass_agrees_with_the_exact_passes() {
        let bbox = PeriodicBox::new(7.3, 9.1);
        let edge = |l: f64, k: i64| {
            let x = MAX_BOXES_AWAY * l;
            f64::from_bits((x.to_bits() as i64 + k) as u64)
        };
        let mut odd = vec![
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            1e50,
            -1e50,
            1.0000001e50,
            0.0,
            -0.0,
        ];
        for k in -3..=3 {
            odd.extend([edge(7.3, k), -edge(7.3, k), edge(9.1, k), -edge(9.1, k)]);
        }
        let base: Vec<Vec3> = (0..40)
            .map(|i| [0.1 * i as f64, 0.2 * i as f64, 0.05 * i as f64])
            .collect();
        let mut cases = 0;
        for (d, &v) in [0usize, 1, 2]
            .iter()
            .flat_map(|d| odd.iter().map(move |v| (*d, v)))
        {
            for at in [0, 17, 39] {
                let mut pos = base.clone();
                pos[at][d] = v;
                for z_gap in [3.0, 1e30] {
                    let (a, b) = (
                        check_extent(&pos, &bbox, z_gap, "p"),
                        check_extent_exact(&pos, &bbox, z_gap),
                    );
                    assert_eq!(
                        a.is_ok(),
                        b.is_ok(),
                        "coordinate {d} of node {at} = {v:e}, gap {z_gap}"
                    );
                    if let (Err(a), Err(b)) = (&a, &b) {
                        let node = |e: &Error| {
                            e.to_string()
                                .split_whitespace()
                                .skip_while(|w| *w != "node")
                                .nth(1)
                                .map(str::to_string)
                        };
                        assert_eq!(node(a), node(b), "{a} / {b}");
                    }
                    cases += 1;
                }
            }
        }
        assert!(cases > 300);
    }

    fn small() -> Tissue {
        Tissue::new(
            vec![[0.5, 0.5, 0.0], [1.5, 0.5, 0.0]],
            vec![Kind::Epithelial, Kind::Stromal],
            PeriodicBox::new(2.0, 2.0),
            Params::default(),
            7,
        )
        .unwrap()
    }

    #[test]
    fn new_refuses_bad_input() {
        let b = PeriodicBox::new(2.0, 2.0);
        let p = Params::default();
        let e = Tissue::new(vec![[2.5, 0.0, 0.0]], vec![Kind::Ghost], b, p, 0).unwrap_err();
        assert!(e.to_string().contains("outside"), "{e}");
        let e = Tissue::new(vec![[0.5, f64::NAN, 0.0]], vec![Kind::Ghost], b, p, 0).unwrap_err();
        assert!(e.to_string().contains("xyz[1]"), "{e}");
        let e = Tissue::new(
            vec![[0.5, 0.5, 0.0]],
            vec![Kind::Ghost],
            PeriodicBox::new(-1.0, 2.0),
            p,
            0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("box_x"), "{e}");
    }

    #[test]
    fn set_positions_is_all_or_nothing() {
        let mut t = small();
        let before = t.positions().to_vec();
        assert!(t
            .set_positions(&[[0.0, 0.0, 0.0], [f64::INFINITY, 0.0, 0.0]])
            .is_err());
        assert_eq!(t.positions(), &before[..]);
        t.set_positions(&[[-0.1, 0.0, 0.0], [3.0, 0.0, 0.0]])
            .unwrap();
        assert_eq!(t.positions()[1], [3.0, 0.0, 0.0]);
    }
}
