//! Scene files (TOML): a lattice, the model parameters, the turnover switches, the run length and outputs,
//! and named variants that override any of them (e.g. `base` with `beta = 0` against `deformable`).
//!
//! Every key is named and checked: an unknown key, a wrong type or an impossible value is refused with the
//! file, the key and the reason, before anything runs.
//!
//! ```toml
//! name = "relaxation"
//! [lattice]
//! size = [8, 10, 2, 1]          # [Nx, Ny, Nz, Ng]
//! perturb = [0.25, 0.25, 0.25]  # amplitude of U(-a, a) per axis
//! [run]
//! duration = 2.0                # h
//! realisations = 20
//! seed = 1                      # realisation k uses seed + k
//! sample_every = 0.01           # h, CSV rows
//! frame_every = 0.1             # h, VTK frames of realisation 0 (0: none)
//! method = "euler"              # "euler" (default), "heun", "rk4", "bs32", "capped_euler"
//! tolerance = 1e-4              # CD: bs32's error tolerance, capped_euler's displacement cap (only these)
//! [params]                      # any epi_params name, e.g. beta = 4.0
//! [turnover]                    # proliferation = "off" | "all" | "by_region"; renewal, anoikis, density_death
//! [constraints]                 # z_anchor = false, pin = false (fixed geometry)
//! [variants.deformable]         # overrides: params = {...}, turnover = {...}, constraints = {...},
//!                               # method = "rk4", tolerance = ... (else run.method, run.tolerance)
//! [measure.migration]           # the migration experiment's measurements (scene::migration):
//! from = 120.0                  # h, start of the measured window
//! track_every = 0.1             # h, cell tracking interval (run.sample_every must be a multiple)
//! speed_bin = 1.0               # CD, x bins of the speed profile
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::integrate::Method;
use crate::lifecycle::{Proliferation, Turnover};
use crate::params::Params;
use crate::scene::lattice::{check_perturbation, LatticeSize};
use crate::scene::migration::MigrationConfig;

#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawScene {
    name: String,
    #[serde(default)]
    description: String,
    lattice: RawLattice,
    run: RawRun,
    #[serde(default)]
    params: BTreeMap<String, f64>,
    #[serde(default)]
    turnover: RawTurnover,
    #[serde(default)]
    constraints: RawConstraints,
    #[serde(default)]
    variants: BTreeMap<String, RawVariant>,
    #[serde(default)]
    measure: RawMeasure,
}

#[derive(Debug, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
struct RawMeasure {
    migration: Option<RawMigration>,
}

#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawMigration {
    from: Option<f64>,
    track_every: Option<f64>,
    speed_bin: Option<f64>,
}

#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawLattice {
    size: [u32; 4],
    #[serde(default)]
    perturb: [f64; 3],
}

#[derive(Debug, Deserialize, Clone)]
#[serde(deny_unknown_fields)]
struct RawRun {
    duration: f64,
    #[serde(default = "one")]
    realisations: u32,
    #[serde(default = "one_u64")]
    seed: u64,
    #[serde(default = "default_sample")]
    sample_every: f64,
    #[serde(default)]
    frame_every: f64,
    #[serde(default)]
    method: Option<String>,
    #[serde(default)]
    tolerance: Option<f64>,
}

fn one() -> u32 {
    1
}
fn one_u64() -> u64 {
    1
}
fn default_sample() -> f64 {
    0.01
}

#[derive(Debug, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
struct RawTurnover {
    proliferation: Option<String>,
    renewal: Option<bool>,
    anoikis: Option<bool>,
    density_death: Option<bool>,
}

#[derive(Debug, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
struct RawConstraints {
    z_anchor: Option<bool>,
    pin: Option<bool>,
}

#[derive(Debug, Deserialize, Clone, Default)]
#[serde(deny_unknown_fields)]
struct RawVariant {
    #[serde(default)]
    params: BTreeMap<String, f64>,
    #[serde(default)]
    method: Option<String>,
    #[serde(default)]
    tolerance: Option<f64>,
    #[serde(default)]
    turnover: RawTurnover,
    #[serde(default)]
    constraints: RawConstraints,
}

/// One fully resolved configuration of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    pub name: String,
    pub params: Params,
    pub turnover: Turnover,
    pub z_anchor: bool,
    /// Fixed geometry: epithelial z pinned at the initial mean epithelial height.
    pub pin: bool,
    /// The time-stepping method: the variant's `method`/`tolerance`, else the scene's `run.method`.
    pub method: Method,
}

/// A checked scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub name: String,
    pub description: String,
    pub size: LatticeSize,
    pub perturb: [f64; 3],
    pub duration: f64,
    pub realisations: u32,
    pub seed: u64,
    pub sample_every: f64,
    pub frame_every: f64,
    /// The scene's time-stepping method (`run.method`, `run.tolerance`; forward Euler by default), the
    /// default of every variant.
    pub method: Method,
    /// At least one; a scene without `[variants]` has one variant named after the scene.
    pub variants: Vec<Variant>,
    /// The migration measurements (`[measure.migration]`), when the scene asks for them.
    pub migration: Option<MigrationConfig>,
}

/// Sets every key of `map`. `Params::set` checks each value against the others, so a key that a later one
/// makes valid (`cycle_max = 0.1` before `cycle_min = 0.05`, in the map's alphabetical order) is retried
/// until a pass sets nothing more; then the first key still refused is the error.
fn apply_params(p: &mut Params, map: &BTreeMap<String, f64>, ctx: &str) -> Result<()> {
    let mut left: Vec<(&String, f64)> = map.iter().map(|(k, v)| (k, *v)).collect();
    while !left.is_empty() {
        let before = left.len();
        let mut first_error = None;
        left.retain(|(k, v)| match p.set(k, *v) {
            Ok(()) => false,
            Err(e) => {
                first_error.get_or_insert_with(|| Error::invalid(format!("{ctx}: key `{k}`: {e}")));
                true
            }
        });
        if left.len() == before {
            if let Some(e) = first_error {
                return Err(e);
            }
        }
    }
    Ok(())
}

fn apply_turnover(t: &mut Turnover, raw: &RawTurnover, ctx: &str) -> Result<()> {
    if let Some(p) = &raw.proliferation {
        t.proliferation = match p.as_str() {
            "off" => Proliferation::Off,
            "all" => Proliferation::All,
            "by_region" => Proliferation::ByRegion,
            other => {
                return Err(Error::invalid(format!(
                    "{ctx}: key `proliferation` = \"{other}\": expected \"off\", \"all\" or \"by_region\""
                )))
            }
        };
    }
    if let Some(v) = raw.renewal {
        t.renewal = v;
    }
    if let Some(v) = raw.anoikis {
        t.anoikis = v;
    }
    if let Some(v) = raw.density_death {
        t.density_death = v;
    }
    Ok(())
}

/// `method` and `tolerance` keys over `base` (a tolerance alone retunes the base method).
fn parse_method(
    base: Method,
    name: &Option<String>,
    tolerance: Option<f64>,
    ctx: &str,
) -> Result<Method> {
    match (name, tolerance) {
        (None, None) => Ok(base),
        (None, Some(t)) => Method::parse(base.name(), t),
        (Some(m), t) => Method::parse(m, t.unwrap_or(0.0)),
    }
    .map_err(|e| Error::invalid(format!("{ctx}: {e}")))
}

fn positive(v: f64, key: &str, ctx: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "{ctx}: key `{key}` = {v} must be finite and > 0"
        )))
    }
}

impl Scene {
    /// Parses and checks scene text; `origin` (the file name) prefixes every message.
    pub fn parse(text: &str, origin: &str) -> Result<Scene> {
        let raw: RawScene =
            toml::from_str(text).map_err(|e| Error::invalid(format!("{origin}: {e}")))?;
        let ctx = origin;
        let size = LatticeSize {
            nx: raw.lattice.size[0],
            ny: raw.lattice.size[1],
            nz: raw.lattice.size[2],
            ng: raw.lattice.size[3],
        };
        size.validate()
            .map_err(|e| Error::invalid(format!("{ctx}: key `lattice.size`: {e}")))?;
        check_perturbation(raw.lattice.perturb)
            .map_err(|e| Error::invalid(format!("{ctx}: key `lattice.perturb`: {e}")))?;
        positive(raw.run.duration, "run.duration", ctx)?;
        positive(raw.run.sample_every, "run.sample_every", ctx)?;
        if !(raw.run.frame_every.is_finite() && raw.run.frame_every >= 0.0) {
            return Err(Error::invalid(format!(
                "{ctx}: key `run.frame_every` = {} must be >= 0",
                raw.run.frame_every
            )));
        }
        if raw.run.realisations == 0 {
            return Err(Error::invalid(format!(
                "{ctx}: key `run.realisations` = 0 must be >= 1"
            )));
        }
        let method = parse_method(
            Method::Euler,
            &raw.run.method,
            raw.run.tolerance,
            &format!("{ctx}: keys `run.method`, `run.tolerance`"),
        )?;
        let mut base = Params::default();
        apply_params(&mut base, &raw.params, &format!("{ctx}: [params]"))?;
        let mut turnover = Turnover::default();
        apply_turnover(&mut turnover, &raw.turnover, &format!("{ctx}: [turnover]"))?;
        let z_anchor = raw.constraints.z_anchor.unwrap_or(false);
        let pin = raw.constraints.pin.unwrap_or(false);
        let mut variants = Vec::new();
        if raw.variants.is_empty() {
            variants.push(Variant {
                name: raw.name.clone(),
                params: base,
                turnover,
                z_anchor,
                pin,
                method,
            });
        }
        for (name, v) in &raw.variants {
            let vctx = format!("{ctx}: [variants.{name}]");
            let mut params = base;
            apply_params(&mut params, &v.params, &vctx)?;
            let mut t = turnover;
            apply_turnover(&mut t, &v.turnover, &vctx)?;
            variants.push(Variant {
                name: name.clone(),
                params,
                turnover: t,
                z_anchor: v.constraints.z_anchor.unwrap_or(z_anchor),
                pin: v.constraints.pin.unwrap_or(pin),
                method: parse_method(
                    method,
                    &v.method,
                    v.tolerance,
                    &format!("{vctx}: keys `method`, `tolerance`"),
                )?,
            });
        }
        for v in &variants {
            if v.params.dt > raw.run.sample_every {
                return Err(Error::invalid(format!(
                    "{ctx}: variant `{}`: `dt` = {} exceeds `run.sample_every` = {}",
                    v.name, v.params.dt, raw.run.sample_every
                )));
            }
        }
        let migration = match &raw.measure.migration {
            None => None,
            Some(m) => {
                let d = MigrationConfig::default();
                let c = MigrationConfig {
                    from: m.from.unwrap_or(d.from),
                    track_every: m.track_every.unwrap_or(d.track_every),
                    speed_bin: m.speed_bin.unwrap_or(d.speed_bin),
                };
                let mctx = format!("{ctx}: [measure.migration]");
                positive(c.track_every, "track_every", &mctx)?;
                positive(c.speed_bin, "speed_bin", &mctx)?;
                if !(c.from.is_finite() && c.from >= 0.0) {
                    return Err(Error::invalid(format!(
                        "{mctx}: key `from` = {} must be finite and >= 0",
                        c.from
                    )));
                }
                for v in &variants {
                    let dt = v.params.dt;
                    let track = (c.track_every / dt).round();
                    let sample = (raw.run.sample_every / dt).round();
                    if track < 1.0
                        || (track * dt - c.track_every).abs() > 1e-9 * c.track_every
                        || sample % track != 0.0
                    {
                        return Err(Error::invalid(format!(
                            "{mctx}: key `track_every` = {}: must be a multiple of `dt` = {} (variant \
                             `{}`) that divides `run.sample_every` = {}",
                            c.track_every, dt, v.name, raw.run.sample_every
                        )));
                    }
                }
                Some(c)
            }
        };
        Ok(Scene {
            name: raw.name,
            description: raw.description,
            size,
            perturb: raw.lattice.perturb,
            duration: raw.run.duration,
            realisations: raw.run.realisations,
            seed: raw.run.seed,
            sample_every: raw.run.sample_every,
            frame_every: raw.run.frame_every,
            method,
            variants,
            migration,
        })
    }

    /// The variant named `name`, if the scene has one.
    pub fn variant(&self, name: &str) -> Option<&Variant> {
        self.variants.iter().find(|v| v.name == name)
    }

    /// Reads and checks a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
        Scene::parse(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
name = "t"
[lattice]
size = [8, 10, 2, 1]
perturb = [0.25, 0.25, 0.25]
[run]
duration = 2.0
realisations = 3
[params]
beta = 4.0
[variants.base]
params = { beta = 0.0 }
[variants.deformable]
"#;

    #[test]
    fn a_variant_is_found_by_its_name_only() {
        let s = Scene::parse(OK, "t.toml").unwrap();
        assert_eq!(s.variant("base").map(|v| v.params.beta), Some(0.0));
        assert_eq!(s.variant("deformable").map(|v| v.params.beta), Some(4.0));
        assert!(s.variant("Base").is_none() && s.variant("").is_none());
    }

    #[test]
    fn parses_variants_with_overrides() {
        let s = Scene::parse(OK, "t.toml").unwrap();
        assert_eq!(s.variants.len(), 2);
        assert_eq!(s.variants[0].name, "base");
        assert_eq!(s.variants[0].params.beta, 0.0);
        assert_eq!(s.variants[1].params.beta, 4.0);
        assert_eq!(s.realisations, 3);
        assert_eq!(s.method, Method::Euler);
        let s = Scene::parse(
            &OK.replace(
                "realisations = 3",
                "realisations = 3\nmethod = \"bs32\"\ntolerance = 1e-5",
            ),
            "t.toml",
        )
        .unwrap();
        assert_eq!(s.method, Method::Bs32 { tolerance: 1e-5 });
        assert!(s.variants.iter().all(|v| v.method == s.method));
        let s = Scene::parse(
            &OK.replace(
                "params = { beta = 0.0 }",
                "params = { beta = 0.0 }\nmethod = \"rk4\"",
            ),
            "t.toml",
        )
        .unwrap();
        assert_eq!(s.variants[0].method, Method::Rk4);
        assert_eq!(s.variants[1].method, Method::Euler);
    }

    #[test]
    fn parameters_that_depend_on_each_other_are_set_in_any_order() {
        // Alphabetically `cycle_max` comes first, and 0.1 is below the default `cycle_min` = 11.
        let short = OK.replace(
            "beta = 4.0",
            "beta = 4.0\ncycle_max = 0.1\ncycle_min = 0.05",
        );
        let s = Scene::parse(&short, "t.toml").unwrap();
        assert_eq!(
            (
                s.variants[0].params.cycle_min,
                s.variants[0].params.cycle_max
            ),
            (0.05, 0.1)
        );
        // A pair that no order makes valid is still refused, naming a key and both values.
        let bad = OK.replace("beta = 4.0", "beta = 4.0\ncycle_max = 3.0\ncycle_min = 5.0");
        let e = Scene::parse(&bad, "t.toml").unwrap_err().to_string();
        assert!(e.contains("t.toml: [params]: key `cycle_m"), "{e}");
        assert!(e.contains('3') && e.contains('5'), "{e}");
    }

    #[test]
    fn malformed_scenes_name_file_key_and_reason() {
        let cases = [
            (
                OK.replace("duration = 2.0", "duration = 2.0\ndurration = 3"),
                "durration",
            ),
            (
                OK.replace("duration = 2.0", "duration = \"long\""),
                "duration",
            ),
            (
                OK.replace("duration = 2.0", "duration = -1.0"),
                "run.duration",
            ),
            (OK.replace("beta = 4.0", "beta = -4.0"), "beta"),
            (OK.replace("beta = 4.0", "kappa = 1.0"), "kappa"),
            (OK.replace("[8, 10, 2, 1]", "[8, 9, 2, 1]"), "lattice.size"),
            (
                OK.replace("realisations = 3", "realisations = 0"),
                "run.realisations",
            ),
            (
                OK.replace("params = { beta = 0.0 }", "params = { dt = 0.0 }"),
                "variants.base",
            ),
            (
                format!("{OK}\n[turnover]\nproliferation = \"sometimes\"\n"),
                "proliferation",
            ),
            (
                OK.replace("realisations = 3", "realisations = 3\nmethod = \"rk5\""),
                "unknown method \"rk5\"",
            ),
            (
                OK.replace("realisations = 3", "realisations = 3\nmethod = \"bs32\""),
                "`tolerance` = 0 must be finite and > 0",
            ),
            (
                OK.replace(
                    "realisations = 3",
                    "realisations = 3\nmethod = \"bs32\"\ntolerance = -1e-4",
                ),
                "run.tolerance",
            ),
            (
                OK.replace(
                    "realisations = 3",
                    "realisations = 3\nmethod = \"rk4\"\ntolerance = 1e-4",
                ),
                "must be 0",
            ),
            (
                OK.replace("realisations = 3", "realisations = 3\nmethod = 4"),
                "method",
            ),
            (
                OK.replace(
                    "params = { beta = 0.0 }",
                    "params = { beta = 0.0 }\nmethod = \"bs32\"",
                ),
                "variants.base",
            ),
        ];
        for (text, key) in cases {
            let e = Scene::parse(&text, "bad.toml").unwrap_err().to_string();
            assert!(e.contains("bad.toml") && e.contains(key), "{key}: {e}");
        }
    }
}
