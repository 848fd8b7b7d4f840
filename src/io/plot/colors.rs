//! Series palette and colour maps.

use super::canvas::Color;

/// Okabe–Ito colour-blind-safe palette (yellow omitted: too light on white), then greys.
pub const PALETTE: [Color; 7] = [
    Color(0, 114, 178),   // blue
    Color(213, 94, 0),    // vermillion
    Color(0, 158, 115),   // bluish green
    Color(230, 159, 0),   // orange
    Color(204, 121, 167), // reddish purple
    Color(86, 180, 233),  // sky blue
    Color(80, 80, 80),    // dark grey
];

/// Colour of the i-th series (cycles through [`PALETTE`]).
pub fn series_color(i: usize) -> Color {
    PALETTE[i % PALETTE.len()]
}

/// Colour map of a heat map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMap {
    /// Blue – white – red (ColorBrewer RdBu, reversed); white is pinned to 0.
    Diverging,
    /// Viridis (perceptually uniform, dark = low), for counts and densities.
    Sequential,
}

const VIRIDIS: [Color; 11] = [
    Color(68, 1, 84),
    Color(72, 36, 117),
    Color(65, 68, 135),
    Color(53, 95, 141),
    Color(42, 120, 142),
    Color(33, 145, 140),
    Color(34, 168, 132),
    Color(68, 191, 112),
    Color(122, 209, 81),
    Color(189, 223, 38),
    Color(253, 231, 37),
];

const RDBU_R: [Color; 11] = [
    Color(5, 48, 97),
    Color(33, 102, 172),
    Color(67, 147, 195),
    Color(146, 197, 222),
    Color(209, 229, 240),
    Color(247, 247, 247),
    Color(253, 219, 199),
    Color(244, 165, 130),
    Color(214, 96, 77),
    Color(178, 24, 43),
    Color(103, 0, 31),
];

impl ColorMap {
    /// Colour at position `t` in [0, 1] (clamped).
    pub fn at(self, t: f64) -> Color {
        let lut: &[Color; 11] = match self {
            ColorMap::Diverging => &RDBU_R,
            ColorMap::Sequential => &VIRIDIS,
        };
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let s = t * 10.0;
        let k = (s.floor() as usize).min(9);
        lut[k].lerp(lut[k + 1], s - k as f64)
    }
}
