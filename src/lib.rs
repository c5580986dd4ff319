//! # bonefrac
//!
//! A dataset factory for synthetic long-bone fractures. A run samples AO/OTA
//! fracture patterns on the unwrapped shaft ([`pattern`]), places each on a
//! hollow bone ([`bone`]), cuts the outer and the canal shell along the
//! pattern and closes the fracture surfaces between them ([`fracture`]), and
//! writes one watertight, labelled mesh per fragment with a Parquet manifest
//! ([`export`], driven by [`dataset`] from a TOML [`config`]).
//!
//! Every stage is a pure function from plain data to plain data with its own
//! error type; only the bone library, the export and the CLI touch the disk.
#![deny(missing_docs)]

pub mod bone;
pub mod config;
pub mod dataset;
pub mod displace;
pub mod export;
pub mod fixtures;
pub mod fracture;
pub mod fsutil;
pub mod manual;
pub mod mesh;
pub mod pattern;
pub mod seeds;
pub mod stats;
pub mod svg;
pub mod vocab;
