//! Time-stepping methods beside forward Euler: Heun (RK2), classic RK4, the embedded Bogacki–Shampine 3(2)
//! pair with error control, and a displacement-capped adaptive Euler.
//!
//! The event grid is always the one of `dt`: removals, divisions and outputs happen between event steps,
//! exactly as with forward Euler. Inside one event step the motion `nu dr/dt = F(r)` is an ODE on a fixed
//! connectivity: the connectivity is updated at the start of the event step (as forward Euler does), and
//! every stage of a Runge–Kutta step evaluates the forces at its stage positions *on that connectivity*
//! (no flips inside a step). The adaptive methods take sub-steps `h <= dt` inside the event interval and
//! update the connectivity after every accepted sub-step (a sub-step is again a fixed-connectivity ODE
//! step). Rest lengths (sister growth, apoptotic shrinking) and the ages are those of the start of the event
//! step; user forces are called with the stage time `t + c h`.
//!
//! Whatever the method, a step that fails (a callback fails, a force or a position is not finite, a node
//! would move more than the displacement bound in one (sub-)step, the adaptive step size underflows) is
//! undone as a whole: the tissue is exactly as it was before that event step, connectivity and event
//! counts included. (Forward Euler, unchanged, keeps the connectivity it refreshed at the unchanged
//! positions and counts that refresh; the positions, time and ages are restored, and stepping on gives
//! bit for bit what an uninterrupted run gives.)

use super::z_anchor_force;
use crate::delaunay::UpdateOutcome;
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::model::Model;
use crate::params::StromaHold;
use crate::tissue::Kind;

/// The time-stepping method of a tissue. Forward Euler is the default (the paper's method).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Method {
    /// `r <- r + (dt / nu) F`: one force evaluation per step, first order.
    #[default]
    Euler,
    /// Heun's method (explicit trapezoid, RK2): two force evaluations per step.
    Heun,
    /// The classic fourth-order Runge–Kutta method: four force evaluations per step.
    Rk4,
    /// Bogacki–Shampine 3(2) with error control: sub-steps are accepted when the max-norm of the embedded
    /// error estimate of the positions is at most `tolerance` (CD, absolute). First same as last.
    Bs32 { tolerance: f64 },
    /// Forward Euler sub-steps of `h = min(remaining, tolerance nu / max |F|)`: no node moves more than
    /// `tolerance` (CD) in one sub-step.
    CappedEuler { tolerance: f64 },
}

/// The method names accepted by [`Method::parse`].
pub const METHOD_NAMES: &str =
    "\"euler\", \"heun\", \"rk4\" (tolerance 0), \"bs32\", \"capped_euler\" (tolerance > 0)";

impl Method {
    /// The method named `name` with `tolerance` (0 for the fixed-step methods; finite and > 0 for the
    /// adaptive ones: the error tolerance of "bs32", the displacement cap of "capped_euler", both in CD).
    pub fn parse(name: &str, tolerance: f64) -> Result<Method> {
        let fixed = |m: Method| {
            if tolerance == 0.0 {
                Ok(m)
            } else {
                Err(Error::invalid(format!(
                    "method \"{name}\" has a fixed step: `tolerance` = {tolerance} must be 0"
                )))
            }
        };
        let adaptive = |m: fn(f64) -> Method| {
            if tolerance.is_finite() && tolerance > 0.0 {
                Ok(m(tolerance))
            } else {
                Err(Error::invalid(format!(
                    "method \"{name}\" is adaptive: `tolerance` = {tolerance} must be finite and > 0"
                )))
            }
        };
        match name {
            "euler" => fixed(Method::Euler),
            "heun" => fixed(Method::Heun),
            "rk4" => fixed(Method::Rk4),
            "bs32" => adaptive(|tolerance| Method::Bs32 { tolerance }),
            "capped_euler" => adaptive(|tolerance| Method::CappedEuler { tolerance }),
            other => Err(Error::invalid(format!(
                "unknown method \"{other}\" (known: {METHOD_NAMES})"
            ))),
        }
    }

    /// The name [`Method::parse`] accepts.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Euler => "euler",
            Method::Heun => "heun",
            Method::Rk4 => "rk4",
            Method::Bs32 { .. } => "bs32",
            Method::CappedEuler { .. } => "capped_euler",
        }
    }

    /// The tolerance (0 for the fixed-step methods).
    pub fn tolerance(&self) -> f64 {
        match self {
            Method::Bs32 { tolerance } | Method::CappedEuler { tolerance } => *tolerance,
            _ => 0.0,
        }
    }
}

/// `x + h sum_s c_s k_s` into `out`.
fn combine(out: &mut Vec<Vec3>, x: &[Vec3], h: f64, terms: &[(f64, &[Vec3])]) {
    out.clear();
    out.extend(x.iter().enumerate().map(|(i, r)| {
        let mut v = [0.0; 3];
        for (c, k) in terms {
            for d in 0..3 {
                v[d] += c * k[i][d];
            }
        }
        [r[0] + h * v[0], r[1] + h * v[1], r[2] + h * v[2]]
    }));
}

/// Refuses a move of any node by more than `bound` from `from` to `to` (both unwrapped).
pub(crate) fn check_displacement(from: &[Vec3], to: &[Vec3], bound: f64) -> Result<()> {
    let mut worst = (0.0f64, 0usize);
    for (i, (a, b)) in from.iter().zip(to).enumerate() {
        let d = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
        if d > worst.0 {
            worst = (d, i);
        }
    }
    if worst.0 > bound {
        return Err(Error::Numerical(format!(
            "node {} would move {:.3e} CD in one step, more than the bound {bound} CD \
             (option `max_displacement`; default the spring cutoff): `dt` is too large for these forces",
            worst.1, worst.0
        )));
    }
    Ok(())
}

/// Stage buffers of the Runge–Kutta methods, kept by the model so that stepping does not allocate.
#[derive(Clone, Debug, Default)]
pub(crate) struct RkWork {
    k: [Vec<Vec3>; 4],
    x0: Vec<Vec3>,
    xs: Vec<Vec3>,
    x1: Vec<Vec3>,
    f: Vec<Vec3>,
}

impl RkWork {
    /// Records the heap arrays (see [`crate::memory`]).
    pub(crate) fn heap(&self, p: &mut crate::memory::HeapParts) {
        for k in &self.k {
            p.vec("k", k);
        }
        p.vec("x0", &self.x0);
        p.vec("xs", &self.xs);
        p.vec("x1", &self.x1);
        p.vec("f", &self.f);
    }
}

impl Model {
    /// The time-stepping method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// Sets the time-stepping method (checked as [`Method::parse`] checks it); on error nothing changes.
    pub fn set_method(&mut self, m: Method) -> Result<()> {
        Method::parse(m.name(), m.tolerance())?;
        self.method = m;
        Ok(())
    }

    /// The displacement bound of one (sub-)step (CD): the option's value, else the spring cutoff.
    pub fn max_displacement(&self) -> f64 {
        self.max_displacement.unwrap_or(self.tissue.params().cutoff)
    }

    /// Sets the displacement bound (finite, > 0); `None` restores the default (the spring cutoff).
    pub fn set_max_displacement(&mut self, bound: Option<f64>) -> Result<()> {
        if let Some(b) = bound {
            if !(b.is_finite() && b > 0.0) {
                return Err(Error::invalid(format!(
                    "`max_displacement` = {b} must be finite and > 0"
                )));
            }
        }
        self.max_displacement = bound;
        Ok(())
    }

    /// Updates the connectivity to the current positions (rebuilds it after a topology change).
    pub(crate) fn update_connectivity(&mut self) -> Result<UpdateOutcome> {
        let t0 = std::time::Instant::now();
        let r = self.update_connectivity_untimed();
        self.times.connectivity += t0.elapsed().as_secs_f64();
        r
    }

    fn update_connectivity_untimed(&mut self) -> Result<UpdateOutcome> {
        if self.conn_stale {
            self.rebuild()?;
            return Ok(UpdateOutcome::Kept);
        }
        let out = self
            .conn
            .refresh(self.tissue.positions(), self.tissue.kinds())?;
        match &out {
            UpdateOutcome::Kept => {}
            UpdateOutcome::Repaired { .. } => self.events.repairs += 1,
            UpdateOutcome::Rebuilt(_) => self.events.rebuilds += 1,
        }
        Ok(out)
    }

    /// `dr/dt` at the positions `x` on the current connectivity, user forces called at `time`: `F / nu`,
    /// less the cells' mean z force (z anchor), with no z motion of pinned epithelial cells. Leaves `x` in
    /// the tissue's positions.
    fn stage_velocity(
        &mut self,
        x: &[Vec3],
        time: f64,
        f: &mut Vec<Vec3>,
        out: &mut Vec<Vec3>,
    ) -> Result<()> {
        self.tissue.positions_mut().copy_from_slice(x);
        let n = x.len();
        f.resize(n, [0.0; 3]);
        self.total_forces_at(f, time)?;
        let nu = self.tissue.params().nu;
        let kinds = self.tissue.kinds();
        let anchor = z_anchor_force(self.options.z_anchor, f, kinds);
        let pinned = self.options.pin_height.is_some();
        let hold = self.tissue.params().stroma_hold();
        out.clear();
        out.extend(f.iter().zip(kinds).map(|(v, k)| {
            if hold == StromaHold::Whole && *k == Kind::Stromal {
                return [0.0; 3];
            }
            let vz = if (pinned && *k == Kind::Epithelial)
                || (hold == StromaHold::Heights && *k == Kind::Stromal)
            {
                0.0
            } else {
                (v[2] - anchor) / nu
            };
            [v[0] / nu, v[1] / nu, vz]
        }));
        Ok(())
    }

    /// One event step of a method other than forward Euler: connectivity update, then one Runge–Kutta step
    /// of `dt` (Heun, RK4) or adaptive sub-steps filling `dt`, then time. Undone as a whole on error.
    pub(crate) fn move_nodes_method(&mut self) -> Result<()> {
        let positions0 = self.tissue.positions().to_vec();
        // Unlike forward Euler (whose refused step keeps the connectivity refreshed at the unchanged
        // positions), these methods restore the connectivity and the event counts exactly.
        let snapshot = (self.conn.clone(), self.events, self.conn_stale);
        let mut w = std::mem::take(&mut self.rk);
        let r = self.update_connectivity().and_then(|_| match self.method {
            Method::Euler => unreachable!("forward Euler runs in move_nodes"),
            Method::Heun | Method::Rk4 => self.fixed_rk_step(&mut w),
            Method::Bs32 { tolerance } => self.adaptive_steps(&mut w, tolerance, true),
            Method::CappedEuler { tolerance } => self.adaptive_steps(&mut w, tolerance, false),
        });
        self.rk = w;
        match r {
            Ok(()) => {
                let dt = self.tissue.params().dt;
                self.tissue.advance(dt, 1);
                Ok(())
            }
            Err(e) => {
                self.tissue.positions_mut().copy_from_slice(&positions0);
                (self.conn, self.events, self.conn_stale) = snapshot;
                Err(e)
            }
        }
    }

    /// One Heun or RK4 step of `dt` from the current positions, committed (pins, wrap).
    fn fixed_rk_step(&mut self, w: &mut RkWork) -> Result<()> {
        let p = *self.tissue.params();
        let (h, t0) = (p.dt, self.tissue.time());
        w.x0.clear();
        w.x0.extend_from_slice(self.tissue.positions());
        let [k1, k2, k3, k4] = &mut w.k;
        let (x0, xs, x1, f) = (&w.x0, &mut w.xs, &mut w.x1, &mut w.f);
        self.stage_velocity(x0, t0, f, k1)?;
        if self.method == Method::Heun {
            combine(xs, x0, h, &[(1.0, k1)]);
            self.stage_velocity(xs, t0 + h, f, k2)?;
            combine(x1, x0, h, &[(0.5, k1), (0.5, k2)]);
        } else {
            combine(xs, x0, h, &[(0.5, k1)]);
            self.stage_velocity(xs, t0 + 0.5 * h, f, k2)?;
            combine(xs, x0, h, &[(0.5, k2)]);
            self.stage_velocity(xs, t0 + 0.5 * h, f, k3)?;
            combine(xs, x0, h, &[(1.0, k3)]);
            self.stage_velocity(xs, t0 + h, f, k4)?;
            let (a, b) = (1.0 / 6.0, 1.0 / 3.0);
            combine(x1, x0, h, &[(a, k1), (b, k2), (b, k3), (a, k4)]);
        }
        check_displacement(x0, x1, self.max_displacement())?;
        self.commit_positions(x1).map(|_| ())
    }

    /// Adaptive sub-steps filling the event interval: Bogacki–Shampine 3(2) (`bs32`) with the error
    /// tolerance `tol`, else capped forward Euler with the displacement cap `tol`. The connectivity is
    /// updated after every accepted sub-step but the last (the next event step updates it first).
    fn adaptive_steps(&mut self, w: &mut RkWork, tol: f64, bs32: bool) -> Result<()> {
        /// Sub-steps allowed in one event step before it is refused.
        const MAX_SUBSTEPS: u32 = 100_000;
        let p = *self.tissue.params();
        let (dt, t0) = (p.dt, self.tissue.time());
        let bound = self.max_displacement();
        let mut s = 0.0;
        let mut h = dt;
        let mut fsal = false;
        let mut count = 0u32;
        loop {
            count += 1;
            if count > MAX_SUBSTEPS {
                return Err(Error::Numerical(format!(
                    "method \"{}\" needed more than {MAX_SUBSTEPS} sub-steps in one event step at t = {t0}",
                    self.method.name()
                )));
            }
            let remaining = dt - s;
            w.x0.clear();
            w.x0.extend_from_slice(self.tissue.positions());
            let [k1, k2, k3, k4] = &mut w.k;
            let (x0, xs, x1, f) = (&w.x0, &mut w.xs, &mut w.x1, &mut w.f);
            if !fsal {
                self.stage_velocity(x0, t0 + s, f, k1)?;
            }
            let (last, next_h);
            if bs32 {
                let last_try = h >= remaining * (1.0 - 1e-12);
                let hh = if last_try { remaining } else { h };
                combine(xs, x0, hh, &[(0.5, k1)]);
                self.stage_velocity(xs, t0 + s + 0.5 * hh, f, k2)?;
                combine(xs, x0, hh, &[(0.75, k2)]);
                self.stage_velocity(xs, t0 + s + 0.75 * hh, f, k3)?;
                combine(
                    x1,
                    x0,
                    hh,
                    &[(2.0 / 9.0, k1), (1.0 / 3.0, k2), (4.0 / 9.0, k3)],
                );
                self.stage_velocity(x1, t0 + s + hh, f, k4)?;
                let mut err = 0.0f64;
                for i in 0..x0.len() {
                    for d in 0..3 {
                        let e = hh
                            * (-5.0 / 72.0 * k1[i][d]
                                + 1.0 / 12.0 * k2[i][d]
                                + 1.0 / 9.0 * k3[i][d]
                                - 0.125 * k4[i][d]);
                        err = err.max(e.abs());
                    }
                }
                if !err.is_finite() {
                    return Err(Error::Numerical(format!(
                        "the error estimate of a bs32 sub-step at t = {} is not finite",
                        t0 + s
                    )));
                }
                let factor = if err == 0.0 {
                    5.0
                } else {
                    (0.9 * (tol / err).powf(1.0 / 3.0)).clamp(0.2, 5.0)
                };
                if err > tol {
                    // Rejected: the stages are recomputed from x0 with a smaller step.
                    h = hh * factor.min(0.9);
                    fsal = true; // k1 at x0 is still valid
                    self.tissue.positions_mut().copy_from_slice(x0);
                    if h < dt * 1e-12 {
                        return Err(Error::Numerical(format!(
                            "the bs32 step size fell below {:.1e} h at t = {}",
                            dt * 1e-12,
                            t0 + s
                        )));
                    }
                    continue;
                }
                last = last_try;
                next_h = if last_try { h } else { hh * factor };
                s += hh;
            } else {
                let vmax = k1
                    .iter()
                    .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                    .fold(0.0f64, f64::max);
                let cap = if vmax > 0.0 {
                    tol / vmax
                } else {
                    f64::INFINITY
                };
                let hh = if cap >= remaining * (1.0 - 1e-12) {
                    remaining
                } else {
                    cap
                };
                if hh < dt * 1e-12 {
                    return Err(Error::Numerical(format!(
                        "the capped_euler step size fell below {:.1e} h at t = {}",
                        dt * 1e-12,
                        t0 + s
                    )));
                }
                last = hh == remaining;
                combine(x1, x0, hh, &[(1.0, k1)]);
                next_h = h;
                s += hh;
            }
            check_displacement(x0, x1, bound)?;
            let wrapped = self.commit_positions(x1)?;
            if last {
                return Ok(());
            }
            h = next_h;
            let kept = matches!(self.update_connectivity()?, UpdateOutcome::Kept);
            // First same as last: k4 was evaluated at x1 on this connectivity.
            fsal = bs32
                && kept
                && !wrapped
                && self.options.pin_height.is_none()
                && self.tissue.params().stroma_hold() == StromaHold::Free;
            if fsal {
                let [k1, _, _, k4] = &mut w.k;
                std::mem::swap(k1, k4);
            }
        }
    }
}
