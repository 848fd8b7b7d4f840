//! Every model parameter of MODEL.md, with the paper's values, addressable by name.
//!
//! `Params` is `#[repr(C)]` and is the C ABI's `epi_params`: a C caller fills one with
//! `epi_params_default` and edits fields directly or through `epi_params_set(p, name, value)`.
//! All fields are `double`. The struct ends in reserved space so that later versions can add parameters
//! without changing its size or the offset of any existing field.

use crate::error::{Error, Result};

/// Model parameters. Units: length in cell diameters (CD), time in hours.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Spring stiffness `k` between cells.
    pub k: f64,
    /// Interaction factor `p` for two cells of the same kind.
    pub p_same: f64,
    /// Interaction factor `p` for an epithelial-stromal pair.
    pub p_diff: f64,
    /// Drag coefficient `nu` of the overdamped motion `nu dr/dt = F`.
    pub nu: f64,
    /// Springs act only on edges shorter than this (CD).
    pub cutoff: f64,
    /// Stiffness of the springs that move ghost nodes.
    pub k_ghost: f64,
    /// Rest length of ordinary springs and ghost springs (CD).
    pub rest_length: f64,
    /// Exponent `alpha` of the bending potential `beta |G|^alpha` (>= 1).
    pub alpha: f64,
    /// Bending stiffness `beta` (`= rho k`).
    pub beta: f64,
    /// Time step (h).
    pub dt: f64,
    /// Initial separation `eps` of the two daughters of a division (CD).
    pub division_separation: f64,
    /// Time `T_grow` over which sister rest lengths grow from `eps` to 1 (h).
    pub growth_time: f64,
    /// Lower bound of the cell-cycle duration `T ~ U(cycle_min, cycle_max)` (h).
    pub cycle_min: f64,
    /// Upper bound of the cell-cycle duration (h).
    pub cycle_max: f64,
    /// Time from the start of apoptosis to removal (h); rest lengths to epithelial neighbours shrink to 0
    /// over its first half.
    pub apoptosis_duration: f64,
    /// Cells younger than this are never chosen for apoptosis (h).
    pub min_death_age: f64,
    /// Density-dependent death: critical area `A_crit` (CD^2).
    pub critical_area: f64,
    /// Migration scene: half-width of the proliferative region around `x_c = W/2` (CD).
    pub proliferative_half_width: f64,
    /// Migration scene: half-width of proliferative plus migratory regions; beyond it cells may die (CD).
    pub migratory_half_width: f64,
    /// Height of the empty gap that closes the slab in z for the triangulation only (CD); edges across it
    /// are longer than the gap, so no force reads them. Must exceed `cutoff`.
    pub z_gap: f64,
    /// Smoothing `delta` (rad) of the bending potential: 0, the default, is the paper's `|G_j|^alpha`;
    /// `delta > 0` selects the *smoothed bending potential* `(G_j^2 + delta^2)^(alpha/2)`, differentiable at
    /// `G_j = 0` (a flat vertex then holds the energy `beta delta^alpha`). Not the paper's model: an option
    /// that must be named. (Added in the first reserved slot: the layout of ABI version 1 is unchanged.)
    pub bending_delta: f64,
    /// The cells' relations from a triangulation of the cells alone, as the published code: 0, the
    /// default, takes every neighbour relation from the one triangulation of all nodes, ghosts included
    /// (MODEL.md); 1 takes the cell-cell edges (springs between cells, anoikis, the division plane, the
    /// apoptotic-neighbour rule of density death) and `S^E` from a second triangulation of the epithelial
    /// and stromal cells only, and keeps the one triangulation of all nodes for the edges with a ghost
    /// end (ghost springs). With ghosts in the triangulation, a ghost that slips between cells removes
    /// their edge and opens holes in `S^E` (README, "Known problems"). Not MODEL.md's connectivity: an
    /// option that must be named. (Added in the second reserved slot.)
    pub cell_triangulation: f64,
    /// The bending force: 0, the default, is the exact `-grad U_b` (MODEL.md); 1 is the formula printed in
    /// the paper's supplement, whose area term has the wrong sign (`F_i = sum_j beta psi'(G_j) [grad_i phi_j
    /// / A_j - (G_j / A_j) grad_i A_j]`): not the gradient of `U_b`, offered to compare with the published
    /// runs. Not MODEL.md's model: an option that must be named. (Added in the third reserved slot.)
    pub bending_supplement: f64,
    /// Bending on closed stars only: 0, the default, sums `beta psi(G_j)` over every vertex of `S^E`
    /// (MODEL.md); 1 leaves out the vertices whose star in `S^E` is open (a vertex of an edge that is not
    /// in exactly two `S^E` triangles: the rim of a hole), whose `G_j = (2 pi - phi_j) / A_j` measures the
    /// missing triangles, not the surface's curvature (a rim vertex of a hole has `G_j` of order 10 and a
    /// bending force that closes the rim onto itself). The force is the exact gradient of the potential
    /// so restricted; `G_j` is still reported for every vertex. Not MODEL.md's model: an option that
    /// must be named. (Added in the fourth reserved slot.)
    pub bending_closed_stars: f64,
    /// Stromal cells move in x and y only: 0, the default, lets them move in 3D (MODEL.md); 1 zeroes the
    /// z component of the total force (model and user forces) on every stromal cell before each move, so
    /// that their heights stay as they are: a rigid support under the epithelium. The forces reported by
    /// `epi_tissue_forces` stay the model's. Not MODEL.md's model: an option that must be named. (Added
    /// in the fifth reserved slot.)
    pub stroma_fixed_z: f64,
    /// A rigid stroma: 0, the default, lets stromal cells move (MODEL.md); 1 keeps every stromal cell
    /// where it is (after each move, and in every stage of the other methods), in x and y as well as in
    /// z (`stroma_fixed_z` holds z only). The forces reported by `epi_tissue_forces` stay the model's.
    /// Not MODEL.md's model: an option that must be named. (Added in the sixth reserved slot.)
    pub stroma_fixed: f64,
    /// Reserved for parameters of later ABI-compatible versions; must be zero.
    pub reserved: [f64; 18],
}

/// The paper's and MODEL.md's values.
pub const DEFAULT_PARAMS: Params = Params {
    k: 20.0,
    p_same: 1.0,
    p_diff: 0.5,
    nu: 2.0,
    cutoff: 1.5,
    k_ghost: 15.0,
    rest_length: 1.0,
    alpha: 1.01,
    beta: 4.0,
    dt: 0.001,
    division_separation: 0.1,
    growth_time: 1.0,
    cycle_min: 11.0,
    cycle_max: 13.0,
    apoptosis_duration: 1.0,
    min_death_age: 1.0,
    // 0.98 * sqrt(3)/2
    critical_area: 0.98 * 0.866_025_403_784_438_6,
    proliferative_half_width: 1.5,
    migratory_half_width: 5.5,
    z_gap: 3.0,
    bending_delta: 0.0,
    cell_triangulation: 0.0,
    bending_supplement: 0.0,
    bending_closed_stars: 0.0,
    stroma_fixed_z: 0.0,
    stroma_fixed: 0.0,
    reserved: [0.0; 18],
};

impl Default for Params {
    fn default() -> Self {
        DEFAULT_PARAMS
    }
}

/// How a parameter's value is constrained.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Domain {
    /// `> 0`
    Positive,
    /// `>= 0`
    NonNegative,
    /// `>= 1` (the bending exponent: below 1 the force `|G|^(alpha - 1)` is unbounded as a vertex flattens)
    AtLeastOne,
    /// `0` or `1` (a switch)
    Switch,
}

type Field = (
    &'static str,
    Domain,
    fn(&Params) -> f64,
    fn(&mut Params, f64),
);

macro_rules! fields {
    ($($name:ident : $dom:ident),* $(,)?) => {
        &[$((stringify!($name), Domain::$dom, |p: &Params| p.$name, |p: &mut Params, v: f64| p.$name = v)),*]
    };
}

/// Every named parameter, in struct order.
const FIELDS: &[Field] = fields![
    k: NonNegative,
    p_same: NonNegative,
    p_diff: NonNegative,
    nu: Positive,
    cutoff: Positive,
    k_ghost: NonNegative,
    rest_length: Positive,
    alpha: AtLeastOne,
    beta: NonNegative,
    dt: Positive,
    division_separation: Positive,
    growth_time: Positive,
    cycle_min: Positive,
    cycle_max: Positive,
    apoptosis_duration: Positive,
    min_death_age: NonNegative,
    critical_area: NonNegative,
    proliferative_half_width: NonNegative,
    migratory_half_width: NonNegative,
    z_gap: Positive,
    bending_delta: NonNegative,
    cell_triangulation: Switch,
    bending_supplement: Switch,
    bending_closed_stars: Switch,
    stroma_fixed_z: Switch,
    stroma_fixed: Switch,
];

/// How the stroma is held, from the switches `stroma_fixed_z` and `stroma_fixed` (the second wins).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum StromaHold {
    /// Stromal cells move in 3D (MODEL.md).
    Free,
    /// They keep their heights (`stroma_fixed_z`).
    Heights,
    /// They do not move (`stroma_fixed`).
    Whole,
}

impl Params {
    /// How the stroma is held ([`StromaHold`]).
    pub(crate) fn stroma_hold(&self) -> StromaHold {
        if self.stroma_fixed != 0.0 {
            StromaHold::Whole
        } else if self.stroma_fixed_z != 0.0 {
            StromaHold::Heights
        } else {
            StromaHold::Free
        }
    }

    /// The names accepted by [`Params::set`] and [`Params::get`], in struct order.
    pub fn names() -> impl Iterator<Item = &'static str> {
        FIELDS.iter().map(|f| f.0)
    }

    fn field(name: &str) -> Result<&'static Field> {
        FIELDS.iter().find(|f| f.0 == name).ok_or_else(|| {
            Error::invalid(format!(
                "unknown parameter name `{name}` (known: {})",
                Self::names().collect::<Vec<_>>().join(", ")
            ))
        })
    }

    /// The value of the parameter `name`.
    pub fn get(&self, name: &str) -> Result<f64> {
        Ok((Self::field(name)?.2)(self))
    }

    /// Sets the parameter `name` to `value` after checking its domain and the cross-field rules; on error
    /// `self` is unchanged.
    pub fn set(&mut self, name: &str, value: f64) -> Result<()> {
        let f = Self::field(name)?;
        check_domain(f.0, f.1, value)?;
        let mut next = *self;
        (f.3)(&mut next, value);
        next.validate()?;
        *self = next;
        Ok(())
    }

    /// Every named value in struct order, then the reserved space (for checkpoints).
    pub fn to_values(&self) -> Vec<f64> {
        let mut v: Vec<f64> = FIELDS.iter().map(|f| (f.2)(self)).collect();
        v.extend_from_slice(&self.reserved);
        v
    }

    /// The inverse of [`Params::to_values`], validated as a whole.
    pub fn from_values(v: &[f64]) -> Result<Params> {
        let mut p = DEFAULT_PARAMS;
        if v.len() != FIELDS.len() + p.reserved.len() {
            return Err(Error::invalid(format!(
                "{} parameter values, expected {}",
                v.len(),
                FIELDS.len() + p.reserved.len()
            )));
        }
        for (f, &x) in FIELDS.iter().zip(v) {
            (f.3)(&mut p, x);
        }
        p.reserved.copy_from_slice(&v[FIELDS.len()..]);
        p.validate()?;
        Ok(p)
    }

    /// Checks every field: finite, within its domain, and the cross-field rules
    /// (`cycle_min <= cycle_max`, `z_gap > cutoff`, reserved space zero).
    pub fn validate(&self) -> Result<()> {
        for f in FIELDS {
            check_domain(f.0, f.1, (f.2)(self))?;
        }
        if self.cycle_min > self.cycle_max {
            return Err(Error::invalid(format!(
                "parameter `cycle_min` = {} exceeds `cycle_max` = {}",
                self.cycle_min, self.cycle_max
            )));
        }
        if self.z_gap <= self.cutoff {
            return Err(Error::invalid(format!(
                "parameter `z_gap` = {} must exceed `cutoff` = {} so that no spring crosses the gap",
                self.z_gap, self.cutoff
            )));
        }
        if let Some(i) = self.reserved.iter().position(|&v| v != 0.0) {
            return Err(Error::invalid(format!(
                "parameter struct field `reserved[{i}]` = {} must be zero (was the struct filled by epi_params_default?)",
                self.reserved[i]
            )));
        }
        Ok(())
    }
}

fn check_domain(name: &str, dom: Domain, v: f64) -> Result<()> {
    if !v.is_finite() {
        return Err(Error::invalid(format!(
            "parameter `{name}` = {v} is not finite"
        )));
    }
    match dom {
        Domain::Positive if v <= 0.0 => Err(Error::invalid(format!(
            "parameter `{name}` = {v} must be > 0"
        ))),
        Domain::AtLeastOne if v < 1.0 => Err(Error::invalid(format!(
            "parameter `{name}` = {v} must be >= 1 (for alpha < 1 the bending force |G|^(alpha-1) is unbounded as a vertex flattens)"
        ))),
        Domain::NonNegative if v < 0.0 => Err(Error::invalid(format!(
            "parameter `{name}` = {v} must be >= 0"
        ))),
        Domain::Switch if v != 0.0 && v != 1.0 => Err(Error::invalid(format!(
            "parameter `{name}` = {v} must be 0 (off) or 1 (on)"
        ))),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_named() {
        let p = Params::default();
        p.validate().unwrap();
        assert_eq!(p.get("k").unwrap(), 20.0);
        assert_eq!(p.get("beta").unwrap(), 4.0);
        assert!((p.critical_area - 0.98 * 3f64.sqrt() / 2.0).abs() < 1e-15);
        assert_eq!(Params::names().count(), FIELDS.len());
    }

    #[test]
    fn set_refuses_out_of_domain_and_leaves_value() {
        let mut p = Params::default();
        for (name, bad) in [
            ("nu", 0.0),
            ("dt", -1.0),
            ("alpha", 0.0),
            ("k", -1.0),
            ("cutoff", 0.0),
            ("beta", f64::NAN),
        ] {
            let before = p;
            let e = p.set(name, bad).unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
            assert_eq!(p, before);
        }
        assert!(p.set("nope", 1.0).unwrap_err().to_string().contains("nope"));
        let e = p.set("alpha", 0.5).unwrap_err().to_string();
        assert!(e.contains("`alpha` = 0.5") && e.contains(">= 1"), "{e}");
        p.set("alpha", 1.0).unwrap();
        p.set("cycle_max", 20.0).unwrap();
        assert_eq!(p.cycle_max, 20.0);
        assert!(p.set("cycle_min", 30.0).is_err());
    }
}
