//! Volumes as NIfTI-1 files through the `nifti` crate: the header (sform =
//! qform, voxel index → mm), gzip at a level or uncompressed, written
//! through a temporary file renamed into place.

use super::{Grid, VolumeError};
use std::path::Path;

fn header(grid: &Grid, description: &str) -> nifti::NiftiHeader {
    let a = grid.affine();
    let [sx, sy, sz] = grid.spacing.map(|s| s as f32);
    let mut d = description.as_bytes().to_vec();
    d.resize(80, 0);
    nifti::NiftiHeader {
        pixdim: [1.0, sx, sy, sz, 1.0, 1.0, 1.0, 1.0],
        // 2 = mm, no time unit.
        xyzt_units: 2,
        // Both transforms: scanner-anatomical (1) for the sform, the same as
        // an identity-rotation qform, so every reader finds the frame.
        sform_code: 1,
        qform_code: 1,
        quatern_b: 0.0,
        quatern_c: 0.0,
        quatern_d: 0.0,
        quatern_x: a[0][3] as f32,
        quatern_y: a[1][3] as f32,
        quatern_z: a[2][3] as f32,
        srow_x: a[0].map(|x| x as f32),
        srow_y: a[1].map(|x| x as f32),
        srow_z: a[2].map(|x| x as f32),
        descrip: d,
        ..Default::default()
    }
}

/// Write a label volume (u8) as NIfTI-1 to `path`, gzip-compressed at
/// `level` (`None`: uncompressed; the extension should say which, `.nii.gz`
/// or `.nii`), through a temporary file renamed into place.
pub fn write_labels_nifti(
    path: &Path,
    grid: &Grid,
    data: &[u8],
    description: &str,
    level: Option<u32>,
) -> Result<(), VolumeError> {
    let arr = array(grid, data)?;
    write_array(path, grid, description, level, |o| o.write_nifti(&arr))
}

/// Write an intensity volume (i16, HU) as NIfTI-1, as [`write_labels_nifti`].
pub fn write_ct_nifti(
    path: &Path,
    grid: &Grid,
    data: &[i16],
    description: &str,
    level: Option<u32>,
) -> Result<(), VolumeError> {
    let arr = array(grid, data)?;
    write_array(path, grid, description, level, |o| o.write_nifti(&arr))
}

/// A label volume's NIfTI bytes (gzip at `level`, or none), written through
/// a temporary file: nifti's writer takes a path.
pub fn labels_nifti_bytes(
    grid: &Grid,
    data: &[u8],
    description: &str,
    level: Option<u32>,
) -> Result<Vec<u8>, VolumeError> {
    via_temp(level, |p| {
        write_labels_nifti(p, grid, data, description, level)
    })
}

/// An intensity volume's NIfTI bytes, as [`labels_nifti_bytes`].
pub fn ct_nifti_bytes(
    grid: &Grid,
    data: &[i16],
    description: &str,
    level: Option<u32>,
) -> Result<Vec<u8>, VolumeError> {
    via_temp(level, |p| write_ct_nifti(p, grid, data, description, level))
}

fn via_temp(
    level: Option<u32>,
    write: impl FnOnce(&Path) -> Result<(), VolumeError>,
) -> Result<Vec<u8>, VolumeError> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir();
    let path = dir.join(format!(
        "bonefrac-{}-{}.nii{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed),
        if level.is_some() { ".gz" } else { "" }
    ));
    write(&path)?;
    let bytes = std::fs::read(&path).map_err(|source| VolumeError::Rename {
        path: path.clone(),
        source,
    });
    let _ = std::fs::remove_file(&path);
    bytes
}

fn array<T: Clone>(grid: &Grid, data: &[T]) -> Result<ndarray::Array3<T>, VolumeError> {
    use ndarray::ShapeBuilder;
    let [nx, ny, nz] = grid.dims;
    ndarray::Array3::from_shape_vec((nx, ny, nz).f(), data.to_vec())
        .map_err(|e| VolumeError::Input(format!("volume buffer: {e}")))
}

fn write_array(
    path: &Path,
    grid: &Grid,
    description: &str,
    level: Option<u32>,
    write: impl FnOnce(nifti::writer::WriterOptions<'_>) -> nifti::Result<()>,
) -> Result<(), VolumeError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".tmp-{}-{name}", std::process::id()));
    let h = header(grid, description);
    // The level only when compressing: nifti's compression_level turns
    // compression on.
    let mut options = nifti::writer::WriterOptions::new(&tmp)
        .reference_header(&h)
        .compress(level.is_some());
    if let Some(l) = level {
        options = options.compression_level(flate2::Compression::new(l));
    }
    write(options).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        VolumeError::Write {
            path: path.to_path_buf(),
            source,
        }
    })?;
    std::fs::rename(&tmp, path).map_err(|source| VolumeError::Rename {
        path: path.to_path_buf(),
        source,
    })
}
