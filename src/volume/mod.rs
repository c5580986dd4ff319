//! Voxel volumes of a case, as a CT segmentation sees it.
//!
//! [`voxelize`] fills a regular grid (axis-aligned, its own spacing per
//! axis) with one label per fragment (0 background, fragment k → k + 1) by
//! casting one ray per grid row along x through the closed fragment meshes
//! (winding numbers, so touching fragments stay apart). [`coverage`] gives
//! each voxel's share inside the meshes (the partial volume) and
//! [`canal_owners`] each canal voxel's fragment; `imaging::ct` builds the
//! synthetic CT on them. [`write_labels_nifti`] and [`write_ct_nifti`]
//! write a volume as NIfTI-1 (`.nii.gz` at a gzip level, or `.nii`) with
//! its affine (voxel index → mm in the grid's frame). [`ct_like_meshes`]
//! extracts each label's iso-surface (naive surface nets) and smooths it
//! lightly: fragment meshes with a segmentation's triangulation and
//! staircase, and no labels.

use crate::mesh::{Label, Mesh};
use glam::DVec3;
use serde::{Deserialize, Serialize};

mod nifti_io;
mod surface;

pub use nifti_io::{ct_nifti_bytes, labels_nifti_bytes, write_ct_nifti, write_labels_nifti};
pub use surface::ct_like_meshes;

/// Options of the voxel output (`[output.volume]`): the grid, the synthetic
/// CT's tissues (HU, each with its source in docs/imaging.md), its limb and
/// its acquisition.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct VolumeOptions {
    /// Write volumes. Default value: false.
    pub enabled: bool,
    /// Voxel side, mm, on every axis unless `spacing_mm` says otherwise. Default value: 0.5.
    pub voxel_mm: f64,
    /// Voxel spacing along x, y, z (z the bone's long axis, the scanner's
    /// table axis), mm: an anisotropic series such as `[0.4, 0.4, 1.0]`.
    /// Default value: none (`voxel_mm` on every axis).
    pub spacing_mm: Option<[f64; 3]>,
    /// Slice thickness (the slice sensitivity profile's FWHM along z), mm.
    /// Default value: none (the z spacing).
    pub slice_mm: Option<f64>,
    /// Air around the limb (or around the bone without a limb), mm. Default value: 2.
    pub margin_mm: f64,
    /// Also write a synthetic CT intensity volume (`ct.nii.gz`). Default value: true.
    pub ct: bool,
    /// Also write the tissue classes (`tissue.nii.gz`: 0 air, 1 skin, 2 fat,
    /// 3 muscle, 4 marrow, 5 cancellous bone, 6 cortical bone). Default value: false.
    pub tissue: bool,
    /// Compression of the `.nii.gz` files: `"default"` (gzip level 6),
    /// `"fast"` (gzip level 1) or `"none"` (`.nii`, uncompressed). Default value: "fast".
    pub compression: String,
    /// Cortical bone, mean, HU (compact bone ROI about 1,441 HU, more in dense
    /// diaphyseal cortex: Buzug 2008). Default value: 1600.
    pub cortex_hu: f64,
    /// Cortical bone, standard deviation of its smooth variation (porosity,
    /// mineralisation), HU. Default value: 120.
    pub cortex_sd_hu: f64,
    /// Cortical shell of the metaphyses and epiphyses around their cancellous
    /// bone, mm (suggested). Default value: 1.
    pub shell_mm: f64,
    /// A bone voxel whose distances to the outside and to the canal add up to
    /// at most this is diaphyseal cortex (the wall between the outer surface
    /// and the canal), mm (suggested; femoral walls are 5.8–6.7 mm). Default value: 12.
    pub wall_mm: f64,
    /// Cancellous bone's bone-volume fraction BV/TV (suggested: with
    /// `trabecula_hu` and `marrow_hu` it gives a mean near the published
    /// cancellous ROI mean of about 314 HU, Buzug 2008). Default value: 0.27.
    pub bvtv: f64,
    /// Trabecular bone tissue, HU (suggested). Default value: 1400.
    pub trabecula_hu: f64,
    /// Size of the trabecular texture (its noise's wavelength), mm
    /// (suggested; trabecular spacing is about 0.5–1.5 mm). Default value: 1.2.
    pub trabecula_mm: f64,
    /// Marrow (in the canal and between the trabeculae), fat-like, HU (fat is
    /// −50 to −100 HU: Buzug 2008). Default value: -80.
    pub marrow_hu: f64,
    /// Draw the limb around the bone: muscle, subcutaneous fat and skin.
    /// Default value: true.
    pub limb: bool,
    /// Muscle around the bone at mid-shaft, in units of the bone's median
    /// cross-section radius (suggested); none: by bone kind (femur 3.2,
    /// humerus 2.4, tibia and fibula 1.6, radius and ulna 1.4). Default value: none.
    pub muscle_radii: Option<f64>,
    /// Subcutaneous fat, mm (suggested). Default value: 10.
    pub fat_mm: f64,
    /// Skin, mm (suggested). Default value: 1.5.
    pub skin_mm: f64,
    /// Skeletal muscle, HU (suggested; 40–60 HU in clinical CT). Default value: 50.
    #[serde(alias = "tissue_hu")]
    pub muscle_hu: f64,
    /// Subcutaneous fat, HU (−50 to −100 HU: Buzug 2008). Default value: -100.
    pub fat_hu: f64,
    /// Skin, HU (suggested). Default value: 30.
    pub skin_hu: f64,
    /// Air, HU. Default value: -1000.
    pub air_hu: f64,
    /// Rays per voxel along y and along z for the partial volume at the bone's
    /// surfaces (the x direction is exact). Default value: 2.
    pub supersample: usize,
    /// The scanner's in-plane point spread, a Gaussian's standard deviation, mm. Default value: 0.4.
    pub blur_mm: f64,
    /// Noise, standard deviation in a uniform region, HU. Default value: 20.
    pub noise_hu: f64,
    /// Grain of the noise: the noise is white noise filtered in each axial
    /// slice by G(σ) − G(2σ) (a band-pass, as a filtered back-projection's
    /// noise power spectrum is), σ in mm. Default value: 0.35.
    pub noise_grain_mm: f64,
    /// Also write CT-like fragment meshes (`ctlike_KK_<role>.ply`, unlabelled iso-surfaces). Default value: true.
    pub ct_meshes: bool,
    /// Taubin smoothing iterations of the CT-like meshes. Default value: 4.
    pub smoothing: usize,
}

impl Default for VolumeOptions {
    fn default() -> Self {
        VolumeOptions {
            enabled: false,
            voxel_mm: 0.5,
            spacing_mm: None,
            slice_mm: None,
            margin_mm: 2.0,
            ct: true,
            tissue: false,
            compression: "fast".into(),
            cortex_hu: 1600.0,
            cortex_sd_hu: 120.0,
            shell_mm: 1.0,
            wall_mm: 12.0,
            bvtv: 0.27,
            trabecula_hu: 1400.0,
            trabecula_mm: 1.2,
            marrow_hu: -80.0,
            limb: true,
            muscle_radii: None,
            fat_mm: 10.0,
            skin_mm: 1.5,
            muscle_hu: 50.0,
            fat_hu: -100.0,
            skin_hu: 30.0,
            air_hu: -1000.0,
            supersample: 2,
            blur_mm: 0.4,
            noise_hu: 20.0,
            noise_grain_mm: 0.35,
            ct_meshes: true,
            smoothing: 4,
        }
    }
}

impl VolumeOptions {
    /// The voxel spacing along x, y, z, mm.
    pub fn spacing(&self) -> [f64; 3] {
        self.spacing_mm.unwrap_or([self.voxel_mm; 3])
    }

    /// The slice thickness, mm.
    pub fn slice_thickness(&self) -> f64 {
        self.slice_mm.unwrap_or(self.spacing()[2])
    }

    /// The gzip level of the written volumes (`None`: uncompressed `.nii`).
    pub fn gzip_level(&self) -> Option<u32> {
        match self.compression.as_str() {
            "none" => None,
            "default" => Some(6),
            _ => Some(1),
        }
    }

    /// The volumes' file extension: `.nii.gz`, or `.nii` uncompressed.
    pub fn extension(&self) -> &'static str {
        if self.gzip_level().is_some() {
            ".nii.gz"
        } else {
            ".nii"
        }
    }
}

/// Why a volume cannot be made or written.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// Bad options or input.
    #[error("volume: {0}")]
    Input(String),
    /// The file could not be written.
    #[error("{path}: writing NIfTI")]
    Write {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: nifti::NiftiError,
    },
    /// The temporary file could not be renamed into place.
    #[error("{path}: renaming into place")]
    Rename {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// A regular grid: voxel (i, j, k) is centred at
/// `origin + (spacing[0]·i, spacing[1]·j, spacing[2]·k)`.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Grid {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Centre of voxel (0, 0, 0), mm.
    pub origin: [f64; 3],
    /// Voxel spacing along x, y, z, mm.
    pub spacing: [f64; 3],
}

impl Grid {
    /// The grid of `spacing` (mm per axis) whose voxel centres cover the box
    /// `lo..hi` (mm) plus one voxel on every side.
    pub fn covering(lo: DVec3, hi: DVec3, spacing: [f64; 3]) -> Result<Grid, VolumeError> {
        if !spacing.iter().all(|s| *s > 0.0 && s.is_finite()) {
            return Err(VolumeError::Input(format!(
                "voxel spacing {spacing:?} mm must be positive"
            )));
        }
        if !(lo.cmple(hi).all() && lo.is_finite() && hi.is_finite()) {
            return Err(VolumeError::Input("no vertex to voxelise".into()));
        }
        let sp = DVec3::from_array(spacing);
        let lo = lo - sp;
        let n = ((hi + sp - lo) / sp).ceil();
        let dims = [n.x as usize + 1, n.y as usize + 1, n.z as usize + 1];
        if dims.iter().map(|d| *d as f64).product::<f64>() > 2.0e9 {
            return Err(VolumeError::Input(format!(
                "{dims:?} voxels at {spacing:?} mm: too many (over 2·10⁹)"
            )));
        }
        Ok(Grid {
            dims,
            origin: lo.to_array(),
            spacing,
        })
    }

    /// The 4×4 affine from voxel index to mm (NIfTI's sform), row-major.
    pub fn affine(&self) -> [[f64; 4]; 4] {
        let [sx, sy, sz] = self.spacing;
        let o = self.origin;
        [
            [sx, 0.0, 0.0, o[0]],
            [0.0, sy, 0.0, o[1]],
            [0.0, 0.0, sz, o[2]],
            [0.0, 0.0, 0.0, 1.0],
        ]
    }

    /// The volume of one voxel, mm³.
    pub fn voxel_volume(&self) -> f64 {
        self.spacing.iter().product()
    }

    /// The centre of voxel (i, j, k), mm.
    pub fn point(&self, i: usize, j: usize, k: usize) -> DVec3 {
        DVec3::from_array(self.origin)
            + DVec3::from_array(self.spacing) * DVec3::new(i as f64, j as f64, k as f64)
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Whether the grid has no voxel.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn centre(&self, i: usize, axis: usize) -> f64 {
        self.origin[axis] + self.spacing[axis] * i as f64
    }
}

/// A labelled volume, x fastest (index i + nx·(j + ny·k)).
#[derive(Clone, Debug)]
pub struct LabelVolume {
    /// The grid.
    pub grid: Grid,
    /// Per voxel: 0 background, fragment k → k + 1.
    pub labels: Vec<u8>,
    /// Per voxel: inside the intact bone's outer surface (cortex or canal),
    /// when the fragments carry labels (the union of their outer-cortex faces).
    pub inside_outer: Option<Vec<bool>>,
}

/// Grid of cubic voxels (`voxel_mm` a side) around the meshes' bounding box
/// plus `margin_mm`.
pub fn grid_around(meshes: &[&Mesh], voxel_mm: f64, margin_mm: f64) -> Result<Grid, VolumeError> {
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for m in meshes {
        if let Some((a, b)) = m.bounding_box() {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    let m = DVec3::splat(margin_mm.max(0.0));
    Grid::covering(lo - m, hi + m, [voxel_mm; 3])
}

/// Crossings of the ray along +x at (y, z) with one surface: (x, +1 leaving / −1 entering).
pub(crate) type Crossing = (f64, i8, u8);

/// Voxelise closed, outward-oriented meshes (fragment k → label k + 1; at
/// most 255). A voxel belongs to the first fragment whose winding number at
/// its centre is non-zero.
pub fn voxelize(meshes: &[&Mesh], grid: Grid) -> Result<LabelVolume, VolumeError> {
    use rayon::prelude::*;
    if meshes.len() > 255 {
        return Err(VolumeError::Input(format!(
            "{} fragments; a u8 label volume holds 255",
            meshes.len()
        )));
    }
    let [nx, ny, nz] = grid.dims;
    let labelled = meshes
        .iter()
        .all(|m| m.labels.contains(&Label::OuterCortex));
    let rows = ny * nz;
    let per_row = row_crossings(meshes, &grid, [0.0, 0.0], labelled);
    debug_assert_eq!(per_row.len(), rows);
    let n_surf = meshes.len();
    let fill: Vec<(Vec<u8>, Vec<bool>)> = per_row
        .into_par_iter()
        .map(|mut cr| {
            cr.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut lab = vec![0u8; nx];
            let mut ins = vec![false; if labelled { nx } else { 0 }];
            let mut wind = vec![0i32; n_surf];
            let mut outer = 0i32;
            let mut ci = 0;
            for i in 0..nx {
                let x = grid.centre(i, 0);
                while ci < cr.len() && cr[ci].0 < x {
                    let (_, s, f) = cr[ci];
                    // Entering a surface from outside crosses a face whose normal points to −x.
                    if f == 255 {
                        outer -= s as i32;
                    } else {
                        wind[f as usize] -= s as i32;
                    }
                    ci += 1;
                }
                if let Some(f) = wind.iter().position(|w| *w != 0) {
                    lab[i] = f as u8 + 1;
                }
                if labelled {
                    ins[i] = outer != 0;
                }
            }
            (lab, ins)
        })
        .collect();
    let mut labels = Vec::with_capacity(grid.len());
    let mut inside = if labelled {
        Some(Vec::with_capacity(grid.len()))
    } else {
        None
    };
    // per_row is ordered k-major, j-minor: row r = j + ny·k, the storage order.
    for (lab, ins) in fill {
        labels.extend_from_slice(&lab);
        if let Some(v) = inside.as_mut() {
            v.extend_from_slice(&ins);
        }
    }
    Ok(LabelVolume {
        grid,
        labels,
        inside_outer: inside,
    })
}

/// Per voxel, the share of its volume inside any of the meshes (`solid`)
/// and inside the outer-cortex surface of all of them together (`outer`,
/// empty when a mesh has no outer-cortex faces): exact along x (each ray's
/// inside intervals cut at the voxel's faces) and sampled by `rays × rays`
/// rays per voxel across y and z. The partial volume a scanner sees at a
/// surface.
#[derive(Clone, Debug)]
pub struct Coverage {
    /// Share inside a mesh, 0..=1, x fastest.
    pub solid: Vec<f32>,
    /// Share inside the outer surface, 0..=1 (empty when unlabelled).
    pub outer: Vec<f32>,
}

/// The [`Coverage`] of `meshes` (closed, outward) on `grid`, with
/// `rays × rays` rays per voxel (at least 1).
pub fn coverage(meshes: &[&Mesh], grid: &Grid, rays: usize) -> Coverage {
    use rayon::prelude::*;
    let rays = rays.max(1);
    let [nx, ny, nz] = grid.dims;
    let labelled = meshes
        .iter()
        .all(|m| m.labels.contains(&Label::OuterCortex));
    let weight = 1.0 / (rays * rays) as f32;
    let (x0, hx) = (grid.origin[0] - 0.5 * grid.spacing[0], grid.spacing[0]);
    let mut solid = vec![0f32; grid.len()];
    let mut outer = vec![0f32; if labelled { grid.len() } else { 0 }];
    for a in 0..rays {
        for b in 0..rays {
            let off = |s: f64, q: usize| ((q as f64 + 0.5) / rays as f64 - 0.5) * s;
            let offset = [off(grid.spacing[1], a), off(grid.spacing[2], b)];
            let per_row = row_crossings(meshes, grid, offset, labelled);
            let add_row = |(cr, (s_row, o_row)): (Vec<Crossing>, (&mut [f32], &mut [f32]))| {
                let mut cr = cr;
                cr.sort_by(|p, q| p.0.total_cmp(&q.0));
                let mut wind = vec![0i32; meshes.len()];
                let (mut inside, mut outer_w) = (0usize, 0i32);
                let (mut s_from, mut o_from) = (f64::NAN, f64::NAN);
                for &(x, sign, f) in &cr {
                    if f == 255 {
                        let was = outer_w != 0;
                        outer_w -= sign as i32;
                        match (was, outer_w != 0) {
                            (false, true) => o_from = x,
                            (true, false) => deposit(o_row, o_from, x, x0, hx, weight),
                            _ => {}
                        }
                    } else {
                        let w = &mut wind[f as usize];
                        let was = *w != 0;
                        *w -= sign as i32;
                        let now = *w != 0;
                        if was != now {
                            let before = inside;
                            inside = if now { inside + 1 } else { inside - 1 };
                            if before == 0 {
                                s_from = x;
                            } else if inside == 0 {
                                deposit(s_row, s_from, x, x0, hx, weight);
                            }
                        }
                    }
                }
            };
            let outer_rows: Vec<&mut [f32]> = if labelled {
                outer.chunks_mut(nx).collect()
            } else {
                (0..ny * nz).map(|_| &mut [][..]).collect()
            };
            per_row
                .into_par_iter()
                .zip(solid.par_chunks_mut(nx).zip(outer_rows))
                .for_each(add_row);
        }
    }
    Coverage { solid, outer }
}

/// Add `weight` × the share of each voxel of `row` (voxel i spans
/// `x0 + hx·i .. x0 + hx·(i + 1)`) that the interval `from..to` covers.
fn deposit(row: &mut [f32], from: f64, to: f64, x0: f64, hx: f64, weight: f32) {
    if row.is_empty() || !(to > from) {
        return;
    }
    let (u, v) = ((from - x0) / hx, (to - x0) / hx);
    let last = row.len() as f64;
    let (u, v) = (u.clamp(0.0, last), v.clamp(0.0, last));
    let (i0, i1) = (u.floor() as usize, (v.ceil() as usize).min(row.len()));
    for (i, cell) in row.iter_mut().enumerate().take(i1).skip(i0) {
        let lo = u.max(i as f64);
        let hi = v.min(i as f64 + 1.0);
        if hi > lo {
            *cell += weight * (hi - lo) as f32;
        }
    }
}

/// Per voxel of `grid`, the fragment whose canal holds its centre (k + 1;
/// 0 outside every canal): inside the outer-cortex surface of all the
/// (assembled, labelled) fragments together and in none of them, owned by
/// the fragment its row last left. Empty when a mesh has no outer-cortex
/// faces.
pub fn canal_owners(meshes: &[&Mesh], grid: &Grid) -> Vec<u8> {
    use rayon::prelude::*;
    let labelled = meshes
        .iter()
        .all(|m| m.labels.contains(&Label::OuterCortex));
    if !labelled || meshes.len() > 255 {
        return Vec::new();
    }
    let nx = grid.dims[0];
    let per_row = row_crossings(meshes, grid, [0.0, 0.0], true);
    let rows: Vec<Vec<u8>> = per_row
        .into_par_iter()
        .map(|mut cr| {
            cr.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut owner = vec![0u8; nx];
            let mut wind = vec![0i32; meshes.len()];
            let (mut outer, mut inside, mut last) = (0i32, 0usize, 0u8);
            let mut ci = 0;
            for (i, o) in owner.iter_mut().enumerate() {
                let x = grid.centre(i, 0);
                while ci < cr.len() && cr[ci].0 < x {
                    let (_, sign, f) = cr[ci];
                    if f == 255 {
                        outer -= sign as i32;
                    } else {
                        let w = &mut wind[f as usize];
                        let was = *w != 0;
                        *w -= sign as i32;
                        match (was, *w != 0) {
                            (false, true) => inside += 1,
                            (true, false) => {
                                inside -= 1;
                                last = f + 1;
                            }
                            _ => {}
                        }
                    }
                    ci += 1;
                }
                if outer != 0 && inside == 0 {
                    *o = last;
                }
            }
            owner
        })
        .collect();
    rows.concat()
}

/// The crossings of every grid row's ray along +x (at the voxel centres'
/// (y, z) moved by `offset` mm) with each mesh (surface k) and, when
/// `outer`, with the outer-cortex faces of all of them together (surface
/// 255: the intact outer surface), unsorted; rows in storage order
/// (j + ny·k). The rays sit a hair off the grid so that none passes exactly
/// through a vertex or an edge of a mesh whose coordinates are round numbers.
pub(crate) fn row_crossings(
    meshes: &[&Mesh],
    grid: &Grid,
    offset: [f64; 2],
    outer: bool,
) -> Vec<Vec<Crossing>> {
    use rayon::prelude::*;
    let [_, ny, nz] = grid.dims;
    let [_, vy, vz] = grid.spacing;
    let (oy, oz) = (grid.origin[1] + offset[0], grid.origin[2] + offset[1]);
    let (ey, ez) = (1.0e-7 * std::f64::consts::PI, 1.0e-7 * std::f64::consts::E);
    // Bin the crossings by row (j, k): triangles in parallel per z-slab.
    (0..nz)
        .into_par_iter()
        .flat_map_iter(|k| {
            let z = oz + vz * k as f64 + ez;
            let mut slab: Vec<Vec<Crossing>> = vec![Vec::new(); ny];
            for (s, m) in meshes.iter().enumerate() {
                for (f, t) in m.triangles.iter().enumerate() {
                    let [a, b, c] = t.map(|i| m.positions[i as usize]);
                    if z < a.z.min(b.z).min(c.z) || z > a.z.max(b.z).max(c.z) {
                        continue;
                    }
                    let j0 = (((a.y.min(b.y).min(c.y)) - oy) / vy).ceil().max(0.0) as usize;
                    let j1 = (((a.y.max(b.y).max(c.y)) - oy) / vy).floor();
                    if j1 < 0.0 {
                        continue;
                    }
                    let j1 = (j1 as usize).min(ny - 1);
                    for j in j0..=j1 {
                        let y = oy + vy * j as f64 + ey;
                        if let Some((x, sign)) = ray_hit(a, b, c, y, z) {
                            slab[j].push((x, sign, s as u8));
                            if outer && m.labels[f] == Label::OuterCortex {
                                slab[j].push((x, sign, 255));
                            }
                        }
                    }
                }
            }
            slab.into_iter()
        })
        .collect()
}

/// Where the ray {(t, y, z)} crosses triangle abc: its x and the sign of the
/// face normal's x component (+1: the ray leaves the solid there).
fn ray_hit(a: DVec3, b: DVec3, c: DVec3, y: f64, z: f64) -> Option<(f64, i8)> {
    let e = |p: DVec3, q: DVec3| (q.y - p.y) * (z - p.z) - (q.z - p.z) * (y - p.y);
    let (w0, w1, w2) = (e(b, c), e(c, a), e(a, b));
    let inside = (w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0) || (w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0);
    let sum = w0 + w1 + w2;
    if !inside || sum == 0.0 {
        return None;
    }
    let x = (w0 * a.x + w1 * b.x + w2 * c.x) / sum;
    let nx = (b - a).cross(c - a).x;
    Some((x, if nx > 0.0 { 1 } else { -1 }))
}
