//! Export: fragment meshes, pattern files, `case.json`, and the Parquet
//! manifests (`cases.parquet`, `fragments.parquet`) written with polars.

mod manifest;

pub use manifest::{
    CaseRow, FragmentRow, read_parquet_rows, write_cases_parquet, write_fragments_parquet,
};
