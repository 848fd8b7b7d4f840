//! VTK XML unstructured grids (`.vtu`, ASCII) that ParaView opens.
//!
//! Nodes are written as points, each also a `VTK_VERTEX` cell so it renders without a glyph filter;
//! optional triangles (the epithelial surface) follow as `VTK_TRIANGLE` cells. Point data arrays carry
//! per-node fields (kind, id, curvature, ...).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::geometry::Vec3;

/// A per-node field.
pub enum PointData<'a> {
    Int(&'a str, &'a [i64]),
    Float(&'a str, &'a [f64]),
}

const VTK_VERTEX: u8 = 1;
const VTK_TRIANGLE: u8 = 5;

/// Renders the grid as a `.vtu` document.
pub fn vtu_string(points: &[Vec3], data: &[PointData], triangles: &[[u32; 3]]) -> Result<String> {
    let n = points.len();
    for d in data {
        let (name, len) = match d {
            PointData::Int(name, v) => (name, v.len()),
            PointData::Float(name, v) => (name, v.len()),
        };
        if len != n {
            return Err(Error::invalid(format!(
                "point data `{name}` has {len} values for {n} points"
            )));
        }
    }
    if let Some(t) = triangles
        .iter()
        .find(|t| t.iter().any(|&v| v as usize >= n))
    {
        return Err(Error::invalid(format!(
            "triangle {t:?} names a node >= {n}"
        )));
    }
    let ncells = n + triangles.len();
    let mut s = String::with_capacity(64 * n + 256);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{ncells}\">"
    );
    s.push_str("<PointData>\n");
    for d in data {
        match d {
            PointData::Int(name, v) => {
                let _ = writeln!(
                    s,
                    "<DataArray type=\"Int64\" Name=\"{name}\" format=\"ascii\">"
                );
                for x in v.iter() {
                    let _ = write!(s, "{x} ");
                }
            }
            PointData::Float(name, v) => {
                let _ = writeln!(
                    s,
                    "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
                );
                for x in v.iter() {
                    let _ = write!(s, "{x:e} ");
                }
            }
        }
        s.push_str("\n</DataArray>\n");
    }
    s.push_str("</PointData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for p in points {
        let _ = writeln!(s, "{:e} {:e} {:e}", p[0], p[1], p[2]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for i in 0..n {
        let _ = write!(s, "{i} ");
    }
    for t in triangles {
        let _ = write!(s, "{} {} {} ", t[0], t[1], t[2]);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 1..=n {
        let _ = write!(s, "{i} ");
    }
    for k in 1..=triangles.len() {
        let _ = write!(s, "{} ", n + 3 * k);
    }
    s.push_str("\n</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in 0..n {
        let _ = write!(s, "{VTK_VERTEX} ");
    }
    for _ in triangles {
        let _ = write!(s, "{VTK_TRIANGLE} ");
    }
    s.push_str("\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    Ok(s)
}

/// Writes the grid to `path` atomically (a temporary file in the same folder, then a rename), so a crash
/// never leaves a half-written file under the final name.
pub fn write_vtu(
    path: &Path,
    points: &[Vec3],
    data: &[PointData],
    triangles: &[[u32; 3]],
) -> Result<()> {
    let doc = vtu_string(points, data, triangles)?;
    write_atomic(path, doc.as_bytes())
}

/// Writes `bytes` to `path` through a temporary sibling and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::Io(format!("{}: {e}", path.display()));
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    {
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vtu_has_counts_and_arrays() {
        let pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.5]];
        let s = vtu_string(&pts, &[PointData::Int("kind", &[0, 1, 2])], &[[0, 1, 2]]).unwrap();
        assert!(s.contains("NumberOfPoints=\"3\" NumberOfCells=\"4\""));
        assert!(s.contains("Name=\"kind\""));
        assert!(s.contains("1 1 1 5"));
        assert!(vtu_string(&pts, &[PointData::Int("kind", &[0])], &[]).is_err());
        assert!(vtu_string(&pts, &[], &[[0, 1, 3]]).is_err());
    }
}
