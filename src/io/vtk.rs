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

/// Writes `bytes` to `path` atomically: into the temporary sibling `<path>.tmp`, fsync of the file, rename
/// over `path`, fsync of the folder (so that the rename itself is on disk). A crash at any point leaves
/// either the previous file or the new one under `path`, never a mixture; a stale `.tmp` is overwritten
/// by the next write.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::Io(format!("{}: {e}", path.display()));
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    {
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        crash_point_for_tests(&mut f, bytes);
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)?;
    sync_folder(path).map_err(io)
}

/// fsync of the folder holding `path`, which makes a rename into it durable. Filesystems that cannot sync
/// a folder (`EINVAL`, unsupported) are accepted: there the rename is as durable as the system makes it.
fn sync_folder(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        match std::fs::File::open(dir).and_then(|d| d.sync_all()) {
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::InvalidInput | std::io::ErrorKind::Unsupported
                ) => {}
            r => return r,
        }
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

/// The environment variable of the crash test (`tests/checkpoint_crash.rs`): `<n>:<k>` makes the `n`-th
/// atomic write of this process (counting from 1) write only the first `k` bytes of its temporary file and
/// then abort the process, as a crash would (`k` >= the length: the whole file, synced, crashing before
/// the rename). Unset (always, outside that test) it costs one environment lookup per write.
pub const CRASH_WRITE_ENV: &str = "EPITHELIUM_TEST_CRASH_WRITE";

fn crash_point_for_tests(f: &mut std::fs::File, bytes: &[u8]) {
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let Some(v) = std::env::var_os(CRASH_WRITE_ENV) else {
        return;
    };
    let nth = WRITES.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
    let spec = v.to_string_lossy();
    let parsed = spec
        .split_once(':')
        .and_then(|(n, k)| Some((n.parse::<u64>().ok()?, k.parse::<usize>().ok()?)));
    if let Some((n, k)) = parsed {
        if n == nth {
            let k = k.min(bytes.len());
            let _ = f.write_all(&bytes[..k]);
            let _ = f.sync_all();
            std::process::abort();
        }
    }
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
