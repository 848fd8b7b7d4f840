//! Checkpoints: the complete state of a model (every node array, time and step count, the random stream's
//! position, the scene switches, the event counts and the triangulation's z period), so that a resumed run
//! continues bit for bit as the uninterrupted one. User forces are code, not state: a host re-registers
//! them after loading.
//!
//! Format (little-endian): the magic `EPICKPT1`, a format version (u32), the payload, and an FNV-1a 64-bit
//! checksum of everything before it. Version 2 adds the time-stepping method (name and tolerance) and the
//! displacement bound `max_displacement`; version 1 files still load, with forward Euler and the default
//! bound (what they were written without). A file that is truncated, corrupted or of another version is refused
//! with a message saying which. Files are written atomically (temporary sibling, fsync, rename): a crash
//! during a write leaves the previous checkpoint intact.

use std::path::Path;

use crate::error::{Error, Result};
use crate::geometry::PeriodicBox;
use crate::lifecycle::Proliferation;
use crate::params::Params;
use crate::tissue::{CellState, Kind, TissueState};

const MAGIC: &[u8; 8] = b"EPICKPT1";
const VERSION: u32 = 2;

/// What a checkpoint holds besides the tissue.
#[derive(Clone, Debug, PartialEq)]
pub struct Extra {
    pub proliferation: Proliferation,
    pub renewal: bool,
    pub anoikis: bool,
    pub density_death: bool,
    pub z_anchor: bool,
    pub pin_height: Option<f64>,
    /// Event counts: divisions, onsets, apoptotic removals, anoikis removals, rebuilds, repairs.
    pub events: [u64; 6],
    /// The z period of the triangulation's 3-torus.
    pub lz: f64,
    /// The time-stepping method (version 2; forward Euler in version 1 files).
    pub method: crate::integrate::Method,
    /// The displacement bound, when set (version 2; the default in version 1 files).
    pub max_displacement: Option<f64>,
    /// Opaque bytes of the caller (the scene runner stores its samples so far).
    pub user: Vec<u8>,
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

struct W(Vec<u8>);
impl W {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        v.iter().for_each(|x| self.f64(*x));
    }
}

struct R<'a> {
    b: &'a [u8],
    at: usize,
}
impl R<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        if self.at + n > self.b.len() {
            return Err(Error::Io(format!(
                "checkpoint truncated at byte {}",
                self.at
            )));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    fn len(&mut self) -> Result<usize> {
        let n = self.u64()? as usize;
        if n > self.b.len() {
            return Err(Error::Io(format!(
                "checkpoint corrupt: length {n} at byte {}",
                self.at
            )));
        }
        Ok(n)
    }
    fn f64s(&mut self) -> Result<Vec<f64>> {
        let n = self.len()?;
        (0..n).map(|_| self.f64()).collect()
    }
}

/// Encodes a tissue state and its extras.
pub fn encode(t: &TissueState, x: &Extra) -> Vec<u8> {
    let mut w = W(Vec::with_capacity(128 * t.pos.len() + 1024));
    w.0.extend_from_slice(MAGIC);
    w.0.extend_from_slice(&VERSION.to_le_bytes());
    w.f64s(&t.params.to_values());
    w.f64(t.bbox.lx);
    w.f64(t.bbox.ly);
    w.u64(t.steps);
    w.f64(t.time);
    w.u64(t.next_id);
    w.u64(t.pos.len() as u64);
    for p in &t.pos {
        p.iter().for_each(|v| w.f64(*v));
    }
    t.kind.iter().for_each(|k| w.u8(*k as u8));
    t.id.iter().for_each(|v| w.u64(*v));
    t.state.iter().for_each(|s| w.u8(*s as u8));
    w.f64s(&t.age);
    w.f64s(&t.apoptosis_start);
    t.sister.iter().for_each(|v| w.u64(*v));
    w.f64s(&t.cycle);
    w.f64s(&t.progress);
    w.0.extend_from_slice(&t.rng_seed);
    w.u64(t.rng_stream);
    w.0.extend_from_slice(&t.rng_word_pos.to_le_bytes());
    w.u8(match x.proliferation {
        Proliferation::Off => 0,
        Proliferation::All => 1,
        Proliferation::ByRegion => 2,
    });
    for b in [
        x.renewal,
        x.anoikis,
        x.density_death,
        x.z_anchor,
        x.pin_height.is_some(),
    ] {
        w.u8(b as u8);
    }
    w.f64(x.pin_height.unwrap_or(0.0));
    x.events.iter().for_each(|v| w.u64(*v));
    w.f64(x.lz);
    let name = x.method.name().as_bytes();
    w.u64(name.len() as u64);
    w.0.extend_from_slice(name);
    w.f64(x.method.tolerance());
    w.u8(x.max_displacement.is_some() as u8);
    w.f64(x.max_displacement.unwrap_or(0.0));
    w.u64(x.user.len() as u64);
    w.0.extend_from_slice(&x.user);
    let sum = fnv1a(&w.0);
    w.u64(sum);
    w.0
}

/// Decodes a checkpoint, checking magic, version, checksum and every length.
pub fn decode(b: &[u8]) -> Result<(TissueState, Extra)> {
    if b.len() < 20 || &b[..8] != MAGIC {
        return Err(Error::Io("not an epithelium checkpoint (bad magic)".into()));
    }
    let (body, tail) = b.split_at(b.len() - 8);
    let sum = u64::from_le_bytes(tail.try_into().unwrap_or([0; 8]));
    if fnv1a(body) != sum {
        return Err(Error::Io(
            "checkpoint checksum mismatch: the file is truncated or corrupted".into(),
        ));
    }
    let version = u32::from_le_bytes(body[8..12].try_into().unwrap_or([0; 4]));
    if version != VERSION && version != 1 {
        return Err(Error::Io(format!(
            "checkpoint format version {version}, this library reads 1 and {VERSION}"
        )));
    }
    let mut r = R { b: body, at: 12 };
    let params = Params::from_values(&r.f64s()?)
        .map_err(|e| Error::Io(format!("checkpoint parameters: {e}")))?;
    let bbox = PeriodicBox::new(r.f64()?, r.f64()?);
    let steps = r.u64()?;
    let time = r.f64()?;
    let next_id = r.u64()?;
    let n = r.len()?;
    let mut pos = Vec::with_capacity(n);
    for _ in 0..n {
        pos.push([r.f64()?, r.f64()?, r.f64()?]);
    }
    let kind = (0..n)
        .map(|i| {
            Kind::from_code(r.u8()? as i32, "checkpoint kinds", i)
                .map_err(|e| Error::Io(e.to_string()))
        })
        .collect::<Result<Vec<_>>>()?;
    let id = (0..n).map(|_| r.u64()).collect::<Result<Vec<_>>>()?;
    let state = (0..n)
        .map(|_| match r.u8()? {
            0 => Ok(CellState::Proliferative),
            1 => Ok(CellState::Differentiated),
            2 => Ok(CellState::Apoptotic),
            s => Err(Error::Io(format!("checkpoint corrupt: cell state {s}"))),
        })
        .collect::<Result<Vec<_>>>()?;
    let age = r.f64s()?;
    let apoptosis_start = r.f64s()?;
    let sister = (0..n).map(|_| r.u64()).collect::<Result<Vec<_>>>()?;
    let cycle = r.f64s()?;
    let progress = r.f64s()?;
    let rng_seed: [u8; 32] = r.take(32)?.try_into().unwrap_or([0; 32]);
    let rng_stream = r.u64()?;
    let rng_word_pos = u128::from_le_bytes(r.take(16)?.try_into().unwrap_or([0; 16]));
    let proliferation = match r.u8()? {
        0 => Proliferation::Off,
        1 => Proliferation::All,
        2 => Proliferation::ByRegion,
        v => return Err(Error::Io(format!("checkpoint corrupt: proliferation {v}"))),
    };
    let flags = [r.u8()?, r.u8()?, r.u8()?, r.u8()?, r.u8()?];
    let pin = r.f64()?;
    let mut events = [0u64; 6];
    for e in events.iter_mut() {
        *e = r.u64()?;
    }
    let lz = r.f64()?;
    let (method, max_displacement) = if version >= 2 {
        let nlen = r.len()?;
        let name = String::from_utf8(r.take(nlen)?.to_vec())
            .map_err(|_| Error::Io("checkpoint corrupt: method name is not text".into()))?;
        let tol = r.f64()?;
        let method = crate::integrate::Method::parse(&name, tol)
            .map_err(|e| Error::Io(format!("checkpoint method: {e}")))?;
        let has = r.u8()?;
        let bound = r.f64()?;
        let md = match has {
            0 => None,
            1 if bound.is_finite() && bound > 0.0 => Some(bound),
            _ => {
                return Err(Error::Io(format!(
                    "checkpoint corrupt: max_displacement {bound}"
                )))
            }
        };
        (method, md)
    } else {
        (crate::integrate::Method::Euler, None)
    };
    let ulen = r.len()?;
    let user = r.take(ulen)?.to_vec();
    let t = TissueState {
        params,
        bbox,
        steps,
        time,
        pos,
        kind,
        id,
        next_id,
        state,
        age,
        apoptosis_start,
        sister,
        cycle,
        progress,
        rng_seed,
        rng_stream,
        rng_word_pos,
    };
    let x = Extra {
        proliferation,
        renewal: flags[0] == 1,
        anoikis: flags[1] == 1,
        density_death: flags[2] == 1,
        z_anchor: flags[3] == 1,
        pin_height: (flags[4] == 1).then_some(pin),
        events,
        lz,
        method,
        max_displacement,
        user,
    };
    Ok((t, x))
}

/// Reads a checkpoint file.
pub fn read(path: &Path) -> Result<(TissueState, Extra)> {
    let b = std::fs::read(path).map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
    decode(&b).map_err(|e| Error::Io(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::Method;

    fn model() -> crate::model::Model {
        let t = crate::scene::lattice::new_lattice(
            crate::scene::lattice::LatticeSize {
                nx: 4,
                ny: 4,
                nz: 2,
                ng: 1,
            },
            [0.1; 3],
            Params::default(),
            3,
        )
        .unwrap();
        crate::model::Model::new(t).unwrap()
    }

    #[test]
    fn version_2_stores_the_method_and_version_1_still_loads() {
        let mut m = model();
        m.set_method(Method::Bs32 { tolerance: 1e-4 }).unwrap();
        m.set_max_displacement(Some(0.5)).unwrap();
        let v2 = m.checkpoint(b"user".to_vec());
        let (_, x) = decode(&v2).unwrap();
        assert_eq!(x.method, Method::Bs32 { tolerance: 1e-4 });
        assert_eq!(x.max_displacement, Some(0.5));
        assert_eq!(x.user, b"user");
        // The same file as version 1 wrote it: no method block (name length, name, tolerance, flag,
        // bound), version 1, checksum recomputed.
        let block = 8 + "bs32".len() + 8 + 1 + 8;
        let user_at = v2.len() - 8 - 4 - 8; // checksum, user bytes, their length
        let mut v1 = v2[..user_at - block].to_vec();
        v1.extend_from_slice(&v2[user_at..v2.len() - 8]);
        v1[8..12].copy_from_slice(&1u32.to_le_bytes());
        let sum = fnv1a(&v1);
        v1.extend_from_slice(&sum.to_le_bytes());
        let (t1, x1) = decode(&v1).unwrap();
        let (t2, _) = decode(&v2).unwrap();
        assert_eq!(t1.pos, t2.pos);
        assert_eq!((x1.method, x1.max_displacement), (Method::Euler, None));
        assert_eq!(x1.user, b"user");
        // Another version is refused, naming both.
        let mut v3 = v2.clone();
        v3[8..12].copy_from_slice(&3u32.to_le_bytes());
        let n = v3.len() - 8;
        let sum = fnv1a(&v3[..n]);
        v3[n..].copy_from_slice(&sum.to_le_bytes());
        let e = decode(&v3).unwrap_err().to_string();
        assert!(
            e.contains("version 3") && e.contains("reads 1 and 2"),
            "{e}"
        );
    }
}
