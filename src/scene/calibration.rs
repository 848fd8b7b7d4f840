//! The supplement's bending-force calibration figure: the hexagonal element of `forces::calibration`
//! evaluated over `C in [0.5, 1]`, `dz in [0, 1]` (51 x 51) for `alpha in {1.01, 1.25, 1.5}` and
//! `rho in {0.1, 0.2}` (`beta = rho k`, `k = 20`), written as `calibration.csv` and `calibration.png`
//! (2 x 3 panels of `|F_interaction| - |F_bending|` with the zero contour, one colour range for all).
//!
//! The zero-contour height `dz*(C)` is read off the grid column at `C` (`C = 0.7` and `0.9` are grid
//! columns): the first height where `net` goes from `> 0` (springs win, the centre rises) to `<= 0`
//! (bending wins, it flattens), linearly interpolated between the two grid heights around the change.
//! `dz = 0` is skipped (there both forces vanish by symmetry). If bending already wins at the first height
//! above 0, the contour lies below the grid's resolution and `dz* = 0`; if it never wins, there is none.
//!
//! Measured (tests; `rho = 0.2` / `0.1`): for `alpha = 1.01` bending wins at the first grid height
//! (`dz = 0.02`) at every `C` of the grid, so `dz* = 0` everywhere (sampled down to `1e-6` at `C = 0.7` it
//! still wins: the true contour is below `1e-6`). For `alpha = 1.5`: `dz*(0.7) = 0.0633 / 0.1356`,
//! `dz*(0.9) = 0.0719 / 0.1419` (bisection on the element: `0.0641 / 0.1360` and `0.0732 / 0.1421`); for
//! `alpha = 1.25`: `dz*(0.7) = 0.0222 / 0.1000`, `dz*(0.9) = 0 / 0.0749`. The `alpha = 1.5` contour rises
//! with compression from `0` at `C = 1` to a maximum at `C = 0.8`-`0.85` (`0.083 / 0.172`) and comes
//! down again under stronger compression (at fixed `dz` the curvature, and so bending, grows much faster
//! as the element shrinks than the springs' push), so `dz*(0.7) < dz*(0.9)`: "the cell will always sit above flat" holds, a monotone rise
//! with compression over the whole `C` range does not. Above `dz ~ 0.5` a second contour appears where
//! the springs become stretched (`C^2 + dz^2 > 1`) and both forces point down; there the difference of
//! magnitudes does not say which way the centre moves (see `forces::calibration`).
//!
//! **The documented disagreement.** The supplement's bending formula (area term `-K grad A` instead of the
//! exact `+K grad A`) agrees with the exact gradient as `dz -> 0` (relative difference `O(dz^2)`: at
//! `C = 0.7`, `dz = 1e-3`, `alpha = 1.01`, `rho = 0.2` the exact `|F_bending| = 0.1205850` and the
//! supplement's `0.1205853`, 2.7e-6 relative), and differs away from flat: at `C = 0.7`, `dz = 0.3` the
//! exact `|F_bending| = 24.349` and the supplement's `30.547` (25% larger), against
//! `|F_interaction| = 11.270`.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::forces::calibration::{calibration_grid, CalibrationParams, CalibrationPoint};
use crate::io::plot::{Figure, HeatMap, Panels};
use crate::io::vtk::write_atomic;

/// The exponents of the figure's columns.
const ALPHAS: [f64; 3] = [1.01, 1.25, 1.5];
/// The ratios `rho = beta / k` of its rows.
const RHOS: [f64; 2] = [0.1, 0.2];
/// The spring constant.
const K: f64 = 20.0;
/// Grid points along each axis.
const GRID: usize = 51;
/// Image size of `calibration.png`.
const WIDTH: u32 = 1800;
const HEIGHT: u32 = 1100;

/// `C_i = 0.5 + i / 100`, `i = 0..51` (so `0.7` and `0.9` are exact grid values).
pub fn compressions() -> Vec<f64> {
    (0..GRID).map(|i| (50 + i) as f64 / 100.0).collect()
}

/// `dz_j = j / 50`, `j = 0..51`.
pub fn heights() -> Vec<f64> {
    (0..GRID).map(|j| j as f64 / 50.0).collect()
}

/// The zero-contour heights of one `(alpha, rho)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContourHeights {
    pub alpha: f64,
    pub rho: f64,
    /// `dz*` at `C = 0.7` and at `C = 0.9`; `None` where bending never wins along the column.
    pub at_07: Option<f64>,
    pub at_09: Option<f64>,
}

/// What [`write_calibration`] found, one entry per `(alpha, rho)`, `rho` major.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationSummary {
    pub heights: Vec<ContourHeights>,
}

impl CalibrationSummary {
    /// The entry of `(alpha, rho)`.
    pub fn get(&self, alpha: f64, rho: f64) -> Option<&ContourHeights> {
        self.heights
            .iter()
            .find(|h| h.alpha == alpha && h.rho == rho)
    }
}

/// One `(alpha, rho)` over the whole grid, row-major in `C` (`out[i * GRID + j]` is `(C_i, dz_j)`).
pub fn evaluate(alpha: f64, rho: f64) -> Result<Vec<CalibrationPoint>> {
    let (cs, dzs) = (compressions(), heights());
    let mut out = vec![CalibrationPoint::default(); cs.len() * dzs.len()];
    let p = CalibrationParams { k: K, alpha, rho };
    calibration_grid(&cs, &dzs, &p, &mut out)
        .map_err(|e| Error::Numerical(format!("calibration alpha {alpha}, rho {rho}: {e}")))?;
    Ok(out)
}

/// `dz*` along one column `(dz_j, net_j)` (see the module doc).
pub fn zero_contour_height(dzs: &[f64], net: &[f64]) -> Option<f64> {
    let j0 = dzs.iter().position(|&d| d > 0.0)?;
    if net[j0] <= 0.0 {
        return Some(0.0);
    }
    (j0 + 1..dzs.len()).find(|&j| net[j] <= 0.0).map(|j| {
        let (a, b) = (net[j - 1], net[j]);
        dzs[j - 1] + (dzs[j] - dzs[j - 1]) * a / (a - b)
    })
}

fn column_height(grid: &[CalibrationPoint], c: f64) -> Option<f64> {
    let i = compressions().iter().position(|&x| x == c)?;
    let col = &grid[i * GRID..(i + 1) * GRID];
    let dzs: Vec<f64> = col.iter().map(|q| q.dz).collect();
    let net: Vec<f64> = col.iter().map(|q| q.net).collect();
    zero_contour_height(&dzs, &net)
}

/// The CSV of every grid point of every `(alpha, rho)`.
fn csv(grids: &[(f64, f64, Vec<CalibrationPoint>)]) -> String {
    let mut s = String::from(
        "alpha,rho,C,dz,F_interaction,F_bending,net,F_bending_supplement,net_supplement\n",
    );
    for (alpha, rho, grid) in grids {
        for q in grid {
            let _ = writeln!(
                s,
                "{alpha},{rho},{},{},{:.10e},{:.10e},{:.10e},{:.10e},{:.10e}",
                q.c, q.dz, q.interaction, q.bending, q.net, q.bending_supplement, q.net_supplement
            );
        }
    }
    s
}

/// Evaluates the figure's grids and writes `calibration.csv` and `calibration.png` into `out_dir`
/// (created if missing); returns `dz*` at `C = 0.7, 0.9` per `(alpha, rho)`.
pub fn write_calibration(out_dir: &Path) -> Result<CalibrationSummary> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| Error::Io(format!("{}: {e}", out_dir.display())))?;
    let mut grids = Vec::new();
    for rho in RHOS {
        for alpha in ALPHAS {
            grids.push((alpha, rho, evaluate(alpha, rho)?));
        }
    }
    write_atomic(&out_dir.join("calibration.csv"), csv(&grids).as_bytes())?;

    // One symmetric colour range for the six panels.
    let m = grids
        .iter()
        .flat_map(|(_, _, g)| g.iter().map(|q| q.net.abs()))
        .fold(0.0f64, f64::max);
    let m = if m > 0.0 { m } else { 1.0 };
    let (cs, dzs) = (compressions(), heights());
    let mut fig = Panels::new(
        2,
        3,
        "Calibration element: |F_{interaction}| - |F_{bending}| on the centre (k = 20, beta = rho k); black: zero contour",
    );
    for (alpha, rho, grid) in &grids {
        // The heat map is row-major in y (dz): transpose the C-major grid.
        let values: Vec<f64> = (0..GRID)
            .flat_map(|j| (0..GRID).map(move |i| grid[i * GRID + j].net))
            .collect();
        let mut h = HeatMap::new(cs.clone(), dzs.clone(), values).labels(
            &format!("alpha = {alpha}, rho = {rho}"),
            "compression C",
            "centre height dz",
            "net force",
        );
        h.range = Some((-m, m));
        fig = fig.push(h);
    }
    let path = out_dir.join("calibration.png");
    fig.save_png(&path, WIDTH, HEIGHT)
        .map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;

    let heights = grids
        .iter()
        .map(|(alpha, rho, g)| ContourHeights {
            alpha: *alpha,
            rho: *rho,
            at_07: column_height(g, 0.7),
            at_09: column_height(g, 0.9),
        })
        .collect();
    Ok(CalibrationSummary { heights })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::forces::calibration::calibration_element;

    fn tmp_dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("epi-calib-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn figure_files_and_the_supplements_finding() {
        let dir = tmp_dir("figure");
        let s = write_calibration(&dir).unwrap();
        for h in &s.heights {
            println!(
                "alpha {} rho {}: dz*(0.7) = {:?}, dz*(0.9) = {:?}",
                h.alpha, h.rho, h.at_07, h.at_09
            );
        }
        assert_eq!(s.heights.len(), 6);
        let p = |alpha, rho| CalibrationParams { k: K, alpha, rho };
        let log_heights: Vec<f64> = (0..=44)
            .map(|k| 1e-6 * 10f64.powf(k as f64 / 10.0))
            .collect();
        for rho in RHOS {
            // alpha = 1.01: the element comes to a near-flat rest however compressed. On the grid bending
            // already wins at the first height, 0.02 (net = -1.53 at rho 0.2, -0.25 at rho 0.1, C = 0.7), so
            // dz* = 0; sampled down to 1e-6 it wins at every height too, so the true contour is below 1e-6.
            let h = s.get(1.01, rho).unwrap();
            assert_eq!(
                (h.at_07, h.at_09),
                (Some(0.0), Some(0.0)),
                "alpha 1.01, rho {rho}"
            );
            for &dz in &log_heights {
                let q = calibration_element(0.7, dz, &p(1.01, rho)).unwrap();
                assert!(
                    q.net < 0.0,
                    "alpha 1.01, rho {rho}, C 0.7, dz {dz}: net {}",
                    q.net
                );
            }
            // alpha = 1.5: above flat at every compression of the figure's middle, and rising with
            // compression from C = 1 (flat) to the maximum near C = 0.83; at C = 0.7 it has come down again
            // below its C = 0.9 height (the documented departure from "dz*(0.7) > dz*(0.9)").
            let g = evaluate(1.5, rho).unwrap();
            let z = |c: f64| column_height(&g, c).unwrap();
            assert_eq!(z(1.0), 0.0);
            assert!(
                z(0.95) > 0.04 && z(0.9) > z(0.95) && z(0.8) > z(0.9),
                "alpha 1.5, rho {rho}"
            );
            assert!(
                z(0.7) < z(0.8) && z(0.7) > 0.05,
                "alpha 1.5, rho {rho}: {}",
                z(0.7)
            );
            for c in [0.6, 0.65, 0.75, 0.85] {
                assert!(z(c) > 0.03, "alpha 1.5, rho {rho}, C {c}: {}", z(c));
            }
            let h = s.get(1.5, rho).unwrap();
            assert_eq!((h.at_07, h.at_09), (Some(z(0.7)), Some(z(0.9))));
            // alpha = 1.25 lies between.
            let m = s.get(1.25, rho).unwrap();
            assert!(m.at_07.unwrap() < z(0.7) && m.at_09.unwrap() < z(0.9));
        }
        // Weaker bending (rho = 0.1), higher rest.
        assert!(s.get(1.5, 0.1).unwrap().at_07 > s.get(1.5, 0.2).unwrap().at_07);

        let text = std::fs::read_to_string(dir.join("calibration.csv")).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "alpha,rho,C,dz,F_interaction,F_bending,net,F_bending_supplement,net_supplement"
        );
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), ALPHAS.len() * RHOS.len() * GRID * GRID);
        assert!(rows.iter().all(|r| r.split(',').count() == 9));
        let png = std::fs::read(dir.join("calibration.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn contour_heights_agree_with_bisection() {
        // The bisection of `forces::calibration`'s tests, on the exact element.
        let bisect = |c: f64, alpha: f64, rho: f64| {
            let net = |dz: f64| {
                calibration_element(c, dz, &CalibrationParams { k: K, alpha, rho })
                    .unwrap()
                    .net
            };
            let (mut a, mut b) = (1e-6, 0.3);
            assert!(net(a) > 0.0 && net(b) < 0.0);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if net(m) > 0.0 {
                    a = m
                } else {
                    b = m
                }
            }
            0.5 * (a + b)
        };
        for rho in RHOS {
            let g = evaluate(1.5, rho).unwrap();
            for c in [0.7, 0.9] {
                let (z, zb) = (column_height(&g, c).unwrap(), bisect(c, 1.5, rho));
                println!("alpha 1.5 rho {rho} C {c}: grid {z:.5}, bisection {zb:.5}");
                assert!((z - zb).abs() < 2e-3, "{z} vs {zb}");
            }
        }
        assert_eq!(zero_contour_height(&[0.0, 0.1], &[0.0, -1.0]), Some(0.0));
        assert_eq!(
            zero_contour_height(&[0.0, 0.1, 0.2], &[0.0, 1.0, 1.0]),
            None
        );
        let z = zero_contour_height(&[0.0, 0.1, 0.2], &[0.0, 1.0, -3.0]).unwrap();
        assert!((z - 0.125).abs() < 1e-15);
    }

    #[test]
    fn supplement_formula_agrees_near_flat_and_differs_at_height() {
        let p = CalibrationParams {
            k: K,
            alpha: 1.01,
            rho: 0.2,
        };
        let near = calibration_element(0.7, 1e-3, &p).unwrap();
        let far = calibration_element(0.7, 0.3, &p).unwrap();
        let rel = |q: &CalibrationPoint| (q.bending_supplement - q.bending) / q.bending;
        println!(
            "C 0.7 dz 1e-3: exact {:.6e}, supplement {:.6e} (rel {:.2e}); dz 0.3: exact {:.6}, supplement {:.6} \
             (rel {:.3}), interaction {:.6}",
            near.bending,
            near.bending_supplement,
            rel(&near),
            far.bending,
            far.bending_supplement,
            rel(&far),
            far.interaction
        );
        assert!(near.bending > 0.0 && rel(&near).abs() < 1e-5);
        assert!(rel(&far) > 0.2);
        // The numbers of the module doc.
        assert!(
            (near.bending - 0.1205850).abs() < 1e-7
                && (near.bending_supplement - 0.1205853).abs() < 1e-7
        );
        assert!(
            (far.bending - 24.349).abs() < 1e-3 && (far.bending_supplement - 30.547).abs() < 1e-3
        );
        assert!((far.interaction - 11.270).abs() < 1e-3);
    }
}
