//! Built bones cached by content hash, so every shard and every rerun of a
//! nightly job does not import (or build) the same bone again.
//!
//! The key is a BLAKE3 hash of the bonefrac version, the BONE spec, the
//! library entries it goes through and the bytes of the mesh file it reads;
//! the entry `DIR/<key>.bone` holds the built bone exactly (the mesh's
//! buffers as little-endian binary, the centerline, profile, diaphysis and
//! metadata as JSON with round-trip floats), so a cached bone gives the same
//! bytes downstream as a fresh one. An entry that is missing, truncated or
//! from another layout is rebuilt and rewritten (atomically).

use super::library::{BoneError, BoneSpec, Library, LibraryBase, parse_spec, resolve};
use super::{Bone, BoneMeta, Centerline, ProfileSample};
use crate::mesh::{Label, Mesh};
use glam::DVec3;
use std::path::{Path, PathBuf};

/// The first bytes of a cache entry (its layout version).
const MAGIC: &[u8; 16] = b"BONEFRAC-BONE 1\n";

/// The revision of bone building in the cache key (see [`cache_key`]).
const BUILD_REVISION: &str = "2026-12-22 import: the shape measured on points one per √3/2 spacing² (anatomy::measure), the anterior of a femur moves with it; the shaft's rings with the sections' corners, zipped by angle and shortest edge";

/// Where a bone came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CacheUse {
    /// No cache asked for.
    Off,
    /// Read from the cache.
    Hit,
    /// Built, and written to the cache.
    Miss,
}

/// The cache key of `spec` resolved with `library`: hex BLAKE3 of the
/// version, the specs it goes through and the mesh bytes it reads (a file
/// that cannot be read adds nothing: resolving it then fails as usual).
pub fn cache_key(spec: &str, library: &Library) -> String {
    let mut h = blake3::Hasher::new();
    h.update(b"bonefrac bone cache\0");
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    // What the build of a bone does, beyond the version: bumped when a
    // change makes the same spec build a different bone, so that caches
    // written before are not read as current.
    h.update(BUILD_REVISION.as_bytes());
    let mut add = |bytes: &[u8]| {
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    let mut spec = spec.to_string();
    for depth in 0..6 {
        add(spec.as_bytes());
        match parse_spec(&spec) {
            Ok(BoneSpec::File { path, .. }) => {
                let bytes = if depth == 0 || path.is_absolute() {
                    std::fs::read(&path).ok()
                } else {
                    match &library.base {
                        LibraryBase::Folder(base) => std::fs::read(base.join(&path)).ok(),
                        LibraryBase::Embedded => path
                            .file_name()
                            .and_then(|n| n.to_str())
                            .and_then(super::embedded::embedded_mesh)
                            .map(|b| b.to_vec()),
                    }
                };
                add(bytes.as_deref().unwrap_or(b""));
                // The canal file of `:canal=` (beside the bone file on the disk).
                if let Ok(BoneSpec::File { path, options }) = parse_spec(&spec)
                    && let Some(file) = &options.canal_file
                {
                    let bone_path = match &library.base {
                        LibraryBase::Folder(base) if depth > 0 && !path.is_absolute() => {
                            base.join(&path)
                        }
                        _ => path.clone(),
                    };
                    let canal = super::import::canal_path(&bone_path, file);
                    add(std::fs::read(canal).ok().as_deref().unwrap_or(b""));
                }
                break;
            }
            Ok(BoneSpec::Named(name)) => match library.get(&name) {
                Some(e) => spec = e.spec.clone(),
                None => break,
            },
            _ => break,
        }
    }
    h.finalize().to_hex().to_string()
}

/// Resolve `spec` with `library` through the cache folder `dir` (created
/// when missing): a hit reads the bone, a miss builds it and writes the entry.
/// A cache that cannot be written is not an error (the bone is returned).
pub fn resolve_cached(
    spec: &str,
    library: &Library,
    dir: Option<&Path>,
) -> Result<(Bone, CacheUse), BoneError> {
    let Some(dir) = dir else {
        return Ok((resolve(spec, library)?, CacheUse::Off));
    };
    let path = entry_path(dir, spec, library);
    if let Some(bone) = std::fs::read(&path).ok().and_then(|b| decode(&b)) {
        return Ok((bone, CacheUse::Hit));
    }
    let bone = resolve(spec, library)?;
    let _ = std::fs::create_dir_all(dir)
        .and_then(|_| crate::fsutil::write_atomic(&path, &encode(&bone)));
    Ok((bone, CacheUse::Miss))
}

/// The entry of `spec` in the cache folder `dir`.
pub fn entry_path(dir: &Path, spec: &str, library: &Library) -> PathBuf {
    dir.join(format!("{}.bone", cache_key(spec, library)))
}

/// The parts of a bone besides its mesh, as JSON.
#[derive(serde::Serialize, serde::Deserialize)]
struct Parts {
    centerline: Centerline,
    profile: Vec<ProfileSample>,
    diaphysis: [f64; 2],
    meta: BoneMeta,
}

/// A bone as a cache entry: MAGIC, the JSON parts' length (u64 LE) and
/// bytes, the vertex and face counts (u64 LE), then positions (3 × f64),
/// triangles (3 × u32), labels (u8) and fragments (u16), little-endian.
pub fn encode(bone: &Bone) -> Vec<u8> {
    let parts = Parts {
        centerline: bone.centerline.clone(),
        profile: bone.profile.clone(),
        diaphysis: bone.diaphysis,
        meta: bone.meta.clone(),
    };
    let json = serde_json::to_vec(&parts).expect("bone parts serialise");
    let m = &bone.mesh;
    let (nv, nf) = (m.positions.len(), m.triangles.len());
    let mut out = Vec::with_capacity(48 + json.len() + nv * 24 + nf * 15);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&(nv as u64).to_le_bytes());
    out.extend_from_slice(&(nf as u64).to_le_bytes());
    for p in &m.positions {
        for x in p.to_array() {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for t in &m.triangles {
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out.extend(m.labels.iter().map(|l| l.code()));
    for f in &m.fragments {
        out.extend_from_slice(&f.to_le_bytes());
    }
    out
}

/// A bone from a cache entry; `None` for anything but a whole, valid entry.
pub fn decode(bytes: &[u8]) -> Option<Bone> {
    let mut at = 0usize;
    let mut take = |n: usize| -> Option<&[u8]> {
        let s = bytes.get(at..at.checked_add(n)?)?;
        at += n;
        Some(s)
    };
    if take(16)? != MAGIC {
        return None;
    }
    let u64_of = |s: &[u8]| u64::from_le_bytes(s.try_into().unwrap()) as usize;
    let jl = u64_of(take(8)?);
    let parts: Parts = serde_json::from_slice(take(jl)?).ok()?;
    let nv = u64_of(take(8)?);
    let nf = u64_of(take(8)?);
    let pos = take(nv.checked_mul(24)?)?;
    let positions: Vec<DVec3> = pos
        .chunks_exact(24)
        .map(|c| {
            let f = |k: usize| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap());
            DVec3::new(f(0), f(1), f(2))
        })
        .collect();
    let tri = take(nf.checked_mul(12)?)?;
    let triangles: Vec<[u32; 3]> = tri
        .chunks_exact(12)
        .map(|c| {
            std::array::from_fn(|k| u32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
        })
        .collect();
    let labels = take(nf)?
        .iter()
        .map(|&c| Label::from_code(c))
        .collect::<Option<Vec<Label>>>()?;
    let fragments: Vec<u16> = take(nf.checked_mul(2)?)?
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect();
    if at != bytes.len() {
        return None;
    }
    let mesh = Mesh {
        positions,
        triangles,
        labels,
        fragments,
    };
    mesh.validate_buffers().ok()?;
    Some(Bone {
        mesh,
        centerline: parts.centerline,
        profile: parts.profile,
        diaphysis: parts.diaphysis,
        meta: parts.meta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(a: &Bone, b: &Bone) {
        let bits = |m: &Mesh| -> Vec<[u64; 3]> {
            m.positions
                .iter()
                .map(|p| p.to_array().map(f64::to_bits))
                .collect()
        };
        assert_eq!(bits(&a.mesh), bits(&b.mesh));
        assert_eq!(a.mesh.triangles, b.mesh.triangles);
        assert_eq!(a.mesh.labels, b.mesh.labels);
        assert_eq!(a.mesh.fragments, b.mesh.fragments);
        assert_eq!(a.centerline, b.centerline);
        assert_eq!(a.diaphysis.map(f64::to_bits), b.diaphysis.map(f64::to_bits));
        let prof = |x: &Bone| -> Vec<[u64; 3]> {
            x.profile
                .iter()
                .map(|s| [s.v, s.radius, s.thickness].map(f64::to_bits))
                .collect()
        };
        assert_eq!(prof(a), prof(b));
        assert_eq!(a.meta, b.meta);
    }

    #[test]
    fn a_cached_bone_is_the_built_one_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let lib = Library::embedded();
        for spec in ["femur:mean:tris=20000", "opensim_ulna_r"] {
            let built = resolve(spec, &lib).unwrap();
            let (first, u1) = resolve_cached(spec, &lib, Some(dir.path())).unwrap();
            let (second, u2) = resolve_cached(spec, &lib, Some(dir.path())).unwrap();
            assert_eq!((u1, u2), (CacheUse::Miss, CacheUse::Hit), "{spec}");
            same(&built, &first);
            same(&built, &second);
            // A damaged entry is rebuilt.
            let entry = entry_path(dir.path(), spec, &lib);
            let bytes = std::fs::read(&entry).unwrap();
            std::fs::write(&entry, &bytes[..bytes.len() - 3]).unwrap();
            assert!(decode(&std::fs::read(&entry).unwrap()).is_none());
            let (third, u3) = resolve_cached(spec, &lib, Some(dir.path())).unwrap();
            assert_eq!(u3, CacheUse::Miss);
            same(&built, &third);
        }
    }

    #[test]
    fn the_key_follows_the_mesh_bytes_and_the_spec() {
        let dir = tempfile::tempdir().unwrap();
        let lib = Library::embedded();
        let path = dir.path().join("a_femur_r.stl");
        let src = super::super::embedded::embedded_mesh("opensim_femur_r.stl").unwrap();
        std::fs::write(&path, src).unwrap();
        let spec = path.display().to_string();
        let k1 = cache_key(&spec, &lib);
        assert_eq!(k1, cache_key(&spec, &lib));
        assert_ne!(k1, cache_key(&format!("{spec}:edge=2"), &lib));
        let mut changed = src.to_vec();
        changed[100] ^= 1;
        std::fs::write(&path, &changed).unwrap();
        assert_ne!(k1, cache_key(&spec, &lib));
        assert_ne!(
            cache_key("opensim_femur_r", &lib),
            cache_key("opensim_tibia_r", &lib)
        );
    }
}
