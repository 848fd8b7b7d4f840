//! A tissue with its connectivity and force workspace: what a C caller's `epi_tissue` handle holds.
//!
//! The connectivity is built when the model is made (so coincident or degenerate input is refused at
//! creation with `EPI_ERR_GEOMETRY`) and rebuilt by [`Model::remesh`]; forces and energies are evaluated on
//! the current connectivity at the current positions.

use crate::connectivity::Connectivity;
use crate::error::{Error, Result};
use crate::geometry::{PeriodicEdge, PeriodicTriangle, Vec3};
use crate::mechanics::{model_energies, model_forces, surface_curvature, Energies, Workspace};
use crate::tissue::Tissue;

/// A tissue and what is derived from it.
#[derive(Clone, Debug)]
pub struct Model {
    tissue: Tissue,
    conn: Connectivity,
    ws: Workspace,
}

impl Model {
    /// Builds the connectivity of `tissue`.
    pub fn new(tissue: Tissue) -> Result<Model> {
        let conn = Self::connect(&tissue)?;
        Ok(Model {
            tissue,
            conn,
            ws: Workspace::default(),
        })
    }

    fn connect(t: &Tissue) -> Result<Connectivity> {
        Connectivity::build(t.positions(), t.kinds(), t.periodic_box(), t.params().z_gap)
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

    /// Moves the nodes (no wrap, no remesh); on error nothing changes.
    pub fn set_positions(&mut self, pos: &[Vec3]) -> Result<()> {
        self.tissue.set_positions(pos)
    }

    /// Rebuilds the connectivity from the current positions; on error the old connectivity stays.
    pub fn remesh(&mut self) -> Result<()> {
        self.conn = Self::connect(&self.tissue)?;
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

    /// The edges (not crossing the z gap), canonical.
    pub fn edges(&self) -> &[PeriodicEdge] {
        self.conn.edges()
    }

    /// The epithelial surface `S^E`.
    pub fn surface(&self) -> &[PeriodicTriangle] {
        self.conn.surface()
    }
}
