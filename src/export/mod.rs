//! Export: fragment meshes (GLB here, the others in [`crate::mesh::io`]), point clouds, pattern files, `case.json`, and the
//! Parquet manifests (`cases.parquet`, `fragments.parquet`, `timings.parquet`)
//! written with polars.

mod coco;
mod correspondence;
mod fragment;
mod glb;
mod manifest;
mod points;
pub mod reduction;

pub use coco::coco_radiographs;
pub use correspondence::{PairPoints, pair_points, pair_points_ply, shared_surface};
pub use fragment::{fragment_bytes, fragment_file_name};
pub use glb::{GlbError, glb_bytes};
pub use manifest::{
    AssemblyPlace, CaseRecord, CaseTimings, ContactRecord, FragmentRecord, ManifestError,
    MaskRecord, RadiographRecord, RunColumns, VolumeRecord, read_parquet_rows, write_cases_parquet,
    write_fragments_parquet, write_timings_parquet,
};
pub use points::{PointCloud, point_cloud_ply, points_by_area, sample_points};
