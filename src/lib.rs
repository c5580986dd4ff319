//! # bonefrac
//!
//! A dataset factory for synthetic long-bone fractures: AO/OTA patterns,
//! watertight labelled fragment meshes that mate exactly, Parquet manifests.
//!
//! ## The pipeline
//!
//! A run is a [`config::Config`] (TOML). [`dataset::generate`] plans it once —
//! every bone built ([`bone::resolve`]: procedural from population statistics,
//! a library name, or an imported mesh with a synthesised canal) and sorted
//! along its centerline ([`fracture::PreparedBone`]), one pattern
//! [`pattern::Engine`] per bone and type from the rule tables
//! ([`pattern::Rules`]) — then runs the cases in parallel. Each case, seeded
//! by [`seeds::case_seed`], goes through the stages, each a pure function
//! from plain data to plain data with its own error type:
//!
//! 1. **Pattern** ([`pattern`]): [`pattern::Engine::sample_valid`] draws a
//!    planar graph on the unwrapped shaft (x in turns, y in units of the
//!    radius R, an outer and an inner polyline per line), validates it
//!    against the tables' line-count, length and fragment rules and checks
//!    that [`pattern::classify()`] names the type it was drawn as.
//! 2. **Placement** ([`fracture::fit_share`], [`fracture::zone_share`]): the
//!    centre as a share of the diaphysis and a rotation, a
//!    [`fracture::Placement`].
//! 3. **Fracture** ([`fracture::PreparedBone::fracture`]): both cortical
//!    shells are charted and cut along the pattern (the paper's
//!    approximation / subdivision / hybrid strategies), the fracture surfaces
//!    are closed between the layers by constrained Delaunay bands and
//!    roughened, and the result is one closed [`mesh::Mesh`] per region, a
//!    [`fracture::Fractured`], checked ([`mesh::check_solid`]) with volumes
//!    that add up to the intact bone's.
//! 4. **Output** ([`export`], [`displace`]): fragment meshes in PLY / OBJ /
//!    STL / GLB ([`mesh::io`]), point clouds, displaced copies with their
//!    poses, and the rows of the Parquet manifests ([`export::CaseRecord`]).
//!
//! [`dataset`] writes each case atomically, journals it for `--resume`,
//! shards and merges runs, and rebuilds the manifests and split lists at the
//! end. The shared names ([`vocab::BoneKind`], [`vocab::AoType`],
//! [`vocab::Zone`], …) live in [`vocab`]; [`fixtures`] holds simple analytic
//! inputs for tests and benches.
//!
//! ## One case by hand
//!
//! ```
//! use bonefrac::{bone, fracture, pattern, seeds};
//!
//! let bone = bone::resolve("femur:mean:tris=12000", &bone::Library::embedded())?;
//! let rules = pattern::Rules::embedded()?;
//! let engine = pattern::Engine::new(&rules, bone.meta.kind, pattern::AoType::B2)?;
//! let (pat, report) = engine.sample_valid(&mut seeds::attempt_rng(7, 0), 200)?;
//! assert!(report.accepted());
//!
//! let prepared = fracture::PreparedBone::new(bone)?;
//! let b = prepared.bone();
//! let share = fracture::fit_share(pat.centre.unwrap_or(0.5), b, &pat, &Default::default(), prepared.long_edge_mm());
//! let v = b.diaphysis[0] + share * (b.diaphysis[1] - b.diaphysis[0]);
//! let placement = fracture::Placement { v_center: v, phi0: 0.0, radius: b.profile_at(v).radius };
//! let broken = prepared.fracture(&pat, &placement, &Default::default(), 1)?;
//! assert_eq!(broken.fragments.len(), 3); // proximal, distal and the wedge
//! let sum: f64 = broken.fragments.iter().map(|f| f.volume).sum();
//! assert!((sum - broken.intact_volume).abs() < 1e-6 * broken.intact_volume);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ## Features
//!
//! `cli` (default): the `bonefrac` binary and its dependencies (clap,
//! anyhow, indicatif, mimalloc). A library user sets
//! `default-features = false`.
//!
//! ## Plumbing
//!
//! `fsutil` (atomic writes), `panics` (caught panics), `svg` (histograms)
//! and `fixtures` (test and bench shapes), like `dataset::journal`,
//! `dataset::publish` and `bone::cache`, are public for the `bonefrac`
//! binary, the tests and the benches only: hidden from these docs, not
//! part of the API, free to change.
//!
//! ## Where the disk is touched
//!
//! [`mesh::io`] (mesh files), [`bone`] (the import and a library listing on
//! the disk), [`pattern::Rules::load`] (rule tables), [`config::Config::load`],
//! [`dataset`] and [`export`] (dataset output, through `fsutil`'s atomic
//! writes), [`one_case`] and [`stats`]. Every other stage is pure.
#![deny(missing_docs)]

pub mod bone;
pub mod config;
pub mod dataset;
pub mod displace;
pub mod errors;
pub mod export;
pub mod extract;
#[doc(hidden)]
pub mod fixtures;
pub mod fracture;
#[doc(hidden)]
pub mod fsutil;
pub mod heightmap;
pub mod imaging;
pub mod mesh;
pub mod one_case;
#[doc(hidden)]
pub mod panics;
pub mod pattern;
pub mod reduction;
pub mod roundtrip;
pub mod seeds;
pub mod stats;
#[doc(hidden)]
pub mod svg;
pub mod view;
pub mod vocab;
pub mod volume;
