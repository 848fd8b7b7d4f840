//! Force kernels: pure functions over flat arrays, one concern per file.
//!
//! This module owns the model's mechanics (MODEL.md, "Forces") and nothing else: it knows positions,
//! node kinds, periodic edges and surface triangles, never the triangulation or the cell cycle.
//!
//! - [`spring`]: linear springs on cell-cell edges and the passive ghost springs, with the energy `U_s`.
//! - [`spring_plan`]: the same springs validated and sorted once per connectivity, for the engine's
//!   repeated evaluations (bitwise the same result).
//! - [`rest_length`]: the rest length `s` of one edge from the states of its two ends.
//! - [`bending`]: the discrete Gaussian curvature `G_j` on the epithelial surface, the bending energy
//!   `U_b = sum_j beta |G_j|^alpha` and its exact gradient.
//! - [`calibration`]: the supplement's hexagonal calibration element.
//!
//! Conventions shared by every kernel:
//! - positions `r: &[Vec3]`, node-major; a neighbour across the periodic boundary is the image
//!   `r[j] + bx.offset(shift)`;
//! - forces are *added* into a caller-owned `&mut [Vec3]` (so the engine can sum several kernels into one
//!   buffer); the hot functions never allocate, scratch comes from the caller;
//! - node kinds are `0 = ghost, 1 = stromal, 2 = epithelial`, as `u8` or `i32` (see [`NodeKind`]);
//! - a kernel that fails returns a [`ForceError`] and never writes NaN into a force. Parameter, length,
//!   index and kind errors, degenerate triangles and non-finite curvature are reported before the force
//!   slice is touched (curvature outputs `g`, `area` may then hold partial sums); the only errors that can
//!   leave a force slice partly updated are the in-loop ones named in each kernel's documentation (a
//!   zero-length or non-finite spring, an overflowing bending force), and then it must be discarded.

pub mod bending;
pub mod calibration;
pub mod rest_length;
pub mod spring;
pub mod spring_plan;

#[cfg(test)]
pub(crate) mod test_support;
#[cfg(test)]
mod timing;
#[cfg(test)]
mod total_tests;

use std::fmt;

/// The kind of a node, as stored in the engine's flat `kinds` array.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NodeKind {
    /// A passive node that caps the tissue: it feels springs, exerts none.
    Ghost = 0,
    /// A cell of the stroma under the epithelium.
    Stromal = 1,
    /// A cell of the epithelial monolayer.
    Epithelial = 2,
}

impl NodeKind {
    /// The kind with code `code` (`0, 1, 2`), or `None` for any other value.
    #[inline]
    pub fn from_code(code: i64) -> Option<NodeKind> {
        match code {
            0 => Some(NodeKind::Ghost),
            1 => Some(NodeKind::Stromal),
            2 => Some(NodeKind::Epithelial),
            _ => None,
        }
    }

    /// Whether the node is a cell (stromal or epithelial), that is not a ghost.
    #[inline]
    pub fn is_cell(self) -> bool {
        self != NodeKind::Ghost
    }
}

/// A value that codes a node kind: implemented for the two integer types the engine and the C API use.
pub trait KindCode: Copy {
    /// The integer code of the kind.
    fn code(self) -> i64;
}

impl KindCode for u8 {
    #[inline]
    fn code(self) -> i64 {
        self as i64
    }
}

impl KindCode for i32 {
    #[inline]
    fn code(self) -> i64 {
        self as i64
    }
}

impl KindCode for NodeKind {
    #[inline]
    fn code(self) -> i64 {
        self as i64
    }
}

/// Why a force kernel refused its input. Every variant names the offending item by index so the engine can
/// report it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ForceError {
    /// A parameter is out of its domain (`name` says which; the kernel's docs give the domain).
    InvalidParameter { name: &'static str },
    /// An input or output slice does not have the length the others imply.
    LengthMismatch {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    /// An edge or triangle names a node index `>= r.len()`.
    NodeOutOfRange { item: usize, node: usize },
    /// A kind code other than 0, 1, 2.
    InvalidKind { node: usize, code: i64 },
    /// A spring edge of length exactly zero: its direction, hence its force, is undefined.
    ZeroLengthEdge { edge: usize },
    /// A spring edge whose length is not finite (a NaN or infinite position).
    NonFiniteEdge { edge: usize },
    /// A surface triangle with `|u x v| = 0` (or non-finite): its normal, angles' gradients and the
    /// bending force are undefined.
    DegenerateTriangle { triangle: usize },
    /// A surface vertex whose curvature `G_j`, or the bending coefficients derived from it, overflowed.
    NonFiniteCurvature { node: usize },
    /// The bending force assembled on a triangle overflowed (edges shorter than about 1e-150): the output
    /// has been partly updated and must be discarded.
    NonFiniteForce { triangle: usize },
}

impl fmt::Display for ForceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ForceError::InvalidParameter { name } => {
                write!(f, "parameter `{name}` is out of range")
            }
            ForceError::LengthMismatch {
                what,
                expected,
                found,
            } => {
                write!(f, "`{what}` has length {found}, expected {expected}")
            }
            ForceError::NodeOutOfRange { item, node } => {
                write!(f, "item {item} refers to node {node}, which does not exist")
            }
            ForceError::InvalidKind { node, code } => {
                write!(f, "node {node} has invalid kind code {code}")
            }
            ForceError::ZeroLengthEdge { edge } => write!(f, "spring edge {edge} has zero length"),
            ForceError::NonFiniteEdge { edge } => {
                write!(f, "spring edge {edge} has a non-finite length")
            }
            ForceError::DegenerateTriangle { triangle } => {
                write!(f, "surface triangle {triangle} is degenerate (zero area)")
            }
            ForceError::NonFiniteCurvature { node } => {
                write!(f, "curvature at surface vertex {node} is not finite")
            }
            ForceError::NonFiniteForce { triangle } => {
                write!(f, "bending force on triangle {triangle} overflowed")
            }
        }
    }
}

impl std::error::Error for ForceError {}

/// Checks that a slice has the expected length.
#[inline]
pub(crate) fn check_len(
    what: &'static str,
    found: usize,
    expected: usize,
) -> Result<(), ForceError> {
    if found == expected {
        Ok(())
    } else {
        Err(ForceError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}
