//! A synthetic CT of a case: the fragments' tissues in a limb, as a scanner
//! sees them.
//!
//! [`render_ct`] takes the fragments in the canonical (RAS) frame and:
//! 1. sets a grid across the bone's long axis (z), cropped to the limb;
//! 2. voxelises the fragments (the exact label volume, one id per
//!    fragment at each voxel's centre) and measures each voxel's share of
//!    bone and of the space inside the outer surface ([`coverage`], exact
//!    along x and `supersample²` rays across): the partial volume;
//! 3. classes the bone in each axial slice by two exact distance
//!    transforms: cortical where its distances to the outside and to the
//!    canal add up to at most `wall_mm` (the diaphyseal wall) or it lies
//!    within `shell_mm` of the outside (the thin shell of the ends), and
//!    cancellous elsewhere (the metaphyses and epiphyses);
//! 4. gives each tissue its HU: cortical bone a mean and a smooth variation;
//!    cancellous bone a trabecular texture (OpenSimplex noise thresholded at
//!    the quantile that gives the stated BV/TV) of trabeculae and marrow;
//!    marrow in the canal; around the bone an elliptical limb per slice
//!    (the bone's cross-section grown by muscle, subcutaneous fat and
//!    skin, the muscle tapering towards the ends), air outside;
//! 5. blurs by the scanner's point spread and slice profile, adds band-pass
//!    noise per slice (`imaging::noise`, see docs/imaging.md) and rounds to i16.
//!
//! The tissue classes at each voxel's centre come with it ([`Tissue`]).

use super::edt::distance_2d;
use super::noise::{add_slice_noise, blur};
use crate::mesh::Mesh;
use crate::vocab::BoneKind;
use crate::volume::{Grid, VolumeError, VolumeOptions, coverage, voxelize};
use glam::{DAffine3, DVec3};
use noise::{NoiseFn, OpenSimplex};
use rayon::prelude::*;

/// The tissue classes of `tissue.nii.gz`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Tissue {
    /// Outside the limb.
    Air = 0,
    /// Skin.
    Skin = 1,
    /// Subcutaneous fat.
    Fat = 2,
    /// Muscle (all soft tissue under the fat).
    Muscle = 3,
    /// Marrow in the canal.
    Marrow = 4,
    /// Cancellous bone (trabeculae and the marrow between them).
    Cancellous = 5,
    /// Cortical bone.
    Cortical = 6,
}

impl Tissue {
    /// Every class, in code order.
    pub const ALL: [Tissue; 7] = [
        Tissue::Air,
        Tissue::Skin,
        Tissue::Fat,
        Tissue::Muscle,
        Tissue::Marrow,
        Tissue::Cancellous,
        Tissue::Cortical,
    ];

    /// The class's name.
    pub fn name(self) -> &'static str {
        match self {
            Tissue::Air => "air",
            Tissue::Skin => "skin",
            Tissue::Fat => "fat",
            Tissue::Muscle => "muscle",
            Tissue::Marrow => "marrow",
            Tissue::Cancellous => "cancellous",
            Tissue::Cortical => "cortical",
        }
    }
}

/// A synthetic CT and its label and tissue volumes, all on one grid (RAS
/// mm: the canonical frame of the meshes given).
#[derive(Clone, Debug)]
pub struct Ct {
    /// The grid.
    pub grid: Grid,
    /// Per voxel: 0 background, fragment k → k + 1 (at the voxel's centre).
    pub labels: Vec<u8>,
    /// Per voxel: the [`Tissue`] at its centre.
    pub tissue: Vec<u8>,
    /// Per voxel: HU.
    pub hu: Vec<i16>,
}

/// Muscle around the bone at mid-shaft, in bone cross-section radii
/// (suggested; a thigh of about 80 mm radius around a 14 mm femur).
fn muscle_radii(kind: BoneKind) -> f64 {
    match kind {
        BoneKind::Femur => 3.2,
        BoneKind::Humerus => 2.4,
        BoneKind::Tibia | BoneKind::Fibula => 1.6,
        BoneKind::Radius | BoneKind::Ulna => 1.4,
    }
}

/// The box around the meshes' vertices.
fn bounds(meshes: &[&Mesh]) -> Option<(DVec3, DVec3)> {
    meshes
        .iter()
        .filter_map(|m| m.bounding_box())
        .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
}

/// The limb's cross-section in one slice: the ellipse (centre, semi-axes in
/// x and y, mm) of the skin's outer surface; the fat and the muscle lie
/// `skin_mm` and `skin_mm + fat_mm` inside it.
#[derive(Clone, Copy, Debug)]
struct Section {
    centre: glam::DVec2,
    axes: glam::DVec2,
}

/// The signed distance (mm, negative inside) from `p` to the ellipse of
/// `centre` and semi-axes `axes` shrunk by `inset` mm, along the ray from
/// the centre.
fn ellipse_distance(p: glam::DVec2, centre: glam::DVec2, axes: glam::DVec2, inset: f64) -> f64 {
    let a = (axes - glam::DVec2::splat(inset)).max(glam::DVec2::splat(1e-6));
    let d = p - centre;
    let r = d.length();
    if r < 1e-12 {
        return -a.min_element();
    }
    let u = d / r;
    let boundary = 1.0 / ((u.x / a.x).powi(2) + (u.y / a.y).powi(2)).sqrt();
    r - boundary
}

/// The share of a voxel `h` mm wide inside a boundary at signed distance
/// `d` (negative inside): a linear ramp over one voxel.
fn inside_share(d: f64, h: f64) -> f64 {
    (0.5 - d / h).clamp(0.0, 1.0)
}

/// The fixed parts of the tissue model for one case.
struct Model<'a> {
    opts: &'a VolumeOptions,
    cortical: OpenSimplex,
    cortical_scale: f64,
    trabecular: OpenSimplex,
    trabecular_threshold: f64,
}

impl Model<'_> {
    fn new(opts: &VolumeOptions, seed: u64) -> Model<'_> {
        let s = |k: u64| (crate::seeds::case_seed(seed, k) >> 32) as u32;
        let cortical = OpenSimplex::new(s(1));
        let trabecular = OpenSimplex::new(s(2));
        // The noise functions' spread, measured once on fixed points.
        let sample = |f: &OpenSimplex| -> Vec<f64> {
            (0..20_000)
                .map(|i| {
                    let t = i as f64;
                    f.get([t * 0.7548776, t * 0.5698403, t * 0.3323199])
                })
                .collect()
        };
        let c = sample(&cortical);
        let sd = (c.iter().map(|x| x * x).sum::<f64>() / c.len() as f64).sqrt();
        let mut t = sample(&trabecular);
        t.sort_by(f64::total_cmp);
        let q = ((1.0 - opts.bvtv.clamp(0.0, 1.0)) * (t.len() - 1) as f64).round() as usize;
        Model {
            opts,
            cortical,
            cortical_scale: opts.cortex_sd_hu / sd.max(1e-9),
            trabecular,
            trabecular_threshold: t[q],
        }
    }

    fn cortical_hu(&self, p: DVec3) -> f64 {
        let q = p / 3.0;
        self.opts.cortex_hu + self.cortical_scale * self.cortical.get(q.to_array())
    }

    fn cancellous_hu(&self, p: DVec3) -> f64 {
        let q = p / self.opts.trabecula_mm;
        if self.trabecular.get(q.to_array()) > self.trabecular_threshold {
            self.opts.trabecula_hu
        } else {
            self.opts.marrow_hu
        }
    }
}

/// The CT of a case's fragments: `assembled` (closed, outward, labelled,
/// in the bone's canonical frame: z along the long axis) moved by `poses`
/// (one rigid motion per fragment in that frame; empty: as assembled), a
/// bone of `kind`, with `opts`; textures and noise from `seed`. The limb
/// follows the posed fragments with the assembled bone's girth (and grows
/// where a fragment would leave it); each canal's marrow moves with its
/// fragment.
pub fn render_ct(
    assembled: &[&Mesh],
    poses: &[DAffine3],
    kind: BoneKind,
    opts: &VolumeOptions,
    seed: u64,
) -> Result<Ct, VolumeError> {
    let displaced = !poses.is_empty();
    if displaced && poses.len() != assembled.len() {
        return Err(VolumeError::Input(format!(
            "{} poses for {} fragments",
            poses.len(),
            assembled.len()
        )));
    }
    let posed_owned: Vec<Mesh> = if displaced {
        assembled
            .iter()
            .zip(poses)
            .map(|(m, t)| Mesh {
                positions: m.positions.iter().map(|p| t.transform_point3(*p)).collect(),
                ..(*m).clone()
            })
            .collect()
    } else {
        Vec::new()
    };
    let posed: Vec<&Mesh> = if displaced {
        posed_owned.iter().collect()
    } else {
        assembled.to_vec()
    };
    let (lo_a, hi_a) =
        bounds(assembled).ok_or_else(|| VolumeError::Input("no vertex to voxelise".into()))?;
    let (lo_p, hi_p) = bounds(&posed).expect("as many vertices as assembled");
    let spacing = opts.spacing();
    let m = opts.margin_mm.max(0.0);
    let z_lo = lo_a.z.min(lo_p.z) - m;
    let z_hi = hi_a.z.max(hi_p.z) + m;
    let limb = Limb::new(assembled, &posed, (z_lo, z_hi), kind, opts);
    // The grid: the limb's cross-sections (or the bone) plus the margin.
    let (mut lo, mut hi) = (lo_a.min(lo_p), hi_a.max(hi_p));
    if opts.limb {
        for s in &limb.sections {
            lo = lo.min((s.centre - s.axes).extend(lo.z));
            hi = hi.max((s.centre + s.axes).extend(hi.z));
        }
    }
    let grow = DVec3::splat(m);
    let grid = Grid::covering(lo - grow, hi + grow, spacing)?;
    let vol = voxelize(&posed, grid)?;
    let cov = coverage(&posed, &grid, opts.supersample);
    let [nx, ny, _] = grid.dims;
    let plane = nx * ny;
    // Marrow: inside the outer surface and in no fragment; for displaced
    // fragments, each canal voxel of the assembled bone carried by its pose.
    let marrow: Vec<bool> = if displaced {
        // On the CT's own lattice: identity poses give the assembled canal.
        let grid_a = grid;
        let owners = crate::volume::canal_owners(assembled, &grid_a);
        let inverse: Vec<DAffine3> = poses.iter().map(|t| t.inverse()).collect();
        // Each fragment's canal voxels' box, carried by its pose.
        let mut canal_box = vec![(DVec3::INFINITY, DVec3::NEG_INFINITY); posed.len()];
        for (v, o) in owners.iter().enumerate() {
            if *o > 0 {
                let p = grid.point(v % nx, (v / nx) % ny, v / plane);
                let b = &mut canal_box[*o as usize - 1];
                *b = (b.0.min(p), b.1.max(p));
            }
        }
        let boxes: Vec<Option<(DVec3, DVec3)>> = canal_box
            .iter()
            .zip(poses)
            .map(|(&(lo, hi), t)| {
                if lo.x > hi.x {
                    return None;
                }
                let corners = (0..8).map(|c| {
                    t.transform_point3(DVec3::new(
                        if c & 1 == 0 { lo.x } else { hi.x },
                        if c & 2 == 0 { lo.y } else { hi.y },
                        if c & 4 == 0 { lo.z } else { hi.z },
                    ))
                });
                let pad = DVec3::from_array(spacing);
                corners
                    .fold(None, |acc: Option<(DVec3, DVec3)>, p| {
                        Some(acc.map_or((p, p), |(a, b)| (a.min(p), b.max(p))))
                    })
                    .map(|(a, b)| (a - pad, b + pad))
            })
            .collect();
        (0..grid.len())
            .into_par_iter()
            .map(|v| {
                if owners.is_empty() || vol.labels[v] > 0 {
                    return false;
                }
                let (i, j, k) = (v % nx, (v / nx) % ny, v / plane);
                let p = grid.point(i, j, k);
                (0..posed.len()).any(|f| {
                    let Some((blo, bhi)) = boxes[f] else {
                        return false;
                    };
                    if p.cmplt(blo).any() || p.cmpgt(bhi).any() {
                        return false;
                    }
                    let q = (inverse[f].transform_point3(p) - DVec3::from_array(grid_a.origin))
                        / DVec3::from_array(grid_a.spacing);
                    let r = q.round();
                    if r.cmplt(DVec3::ZERO).any() {
                        return false;
                    }
                    let (a, b, c) = (r.x as usize, r.y as usize, r.z as usize);
                    let [ax, ay, az] = grid_a.dims;
                    a < ax && b < ay && c < az && owners[a + ax * (b + ay * c)] as usize == f + 1
                })
            })
            .collect()
    } else {
        match &vol.inside_outer {
            Some(v) => (0..grid.len())
                .map(|i| v[i] && vol.labels[i] == 0)
                .collect(),
            None => vec![false; grid.len()],
        }
    };
    let model = Model::new(opts, seed);
    let mut hu = vec![0f32; grid.len()];
    let mut tissue = vec![0u8; grid.len()];
    hu.par_chunks_mut(plane)
        .zip(tissue.par_chunks_mut(plane))
        .enumerate()
        .for_each(|(k, (hu_k, tissue_k))| {
            let at = k * plane;
            let bone = |i: usize| vol.labels[at + i] > 0;
            let inside: Vec<bool> = (0..plane).map(|i| bone(i) || marrow[at + i]).collect();
            // The distances, over the box of the slice's bone plus a ring
            // (outside, so the nearest outside point is always in it).
            let (mut i0, mut i1, mut j0, mut j1) = (usize::MAX, 0, usize::MAX, 0);
            for j in 0..ny {
                for i in 0..nx {
                    if inside[i + nx * j] {
                        (i0, i1, j0, j1) = (i0.min(i), i1.max(i), j0.min(j), j1.max(j));
                    }
                }
            }
            let window = (i0 <= i1).then(|| {
                let (i0, j0) = (i0.saturating_sub(1), j0.saturating_sub(1));
                let (i1, j1) = ((i1 + 1).min(nx - 1), (j1 + 1).min(ny - 1));
                (i0, j0, i1 - i0 + 1, j1 - j0 + 1)
            });
            let (d_out, d_canal) = match window {
                Some((i0, j0, wx, wy)) => {
                    let sub = |f: &dyn Fn(usize) -> bool| -> Vec<bool> {
                        (0..wx * wy)
                            .map(|q| f(i0 + q % wx + nx * (j0 + q / wx)))
                            .collect()
                    };
                    let outside = sub(&|v| !inside[v]);
                    let canal = sub(&|v| marrow[at + v]);
                    let (sx, sy) = (spacing[0] as f32, spacing[1] as f32);
                    (
                        distance_2d(&outside, wx, wy, sx, sy),
                        distance_2d(&canal, wx, wy, sx, sy),
                    )
                }
                None => (Vec::new(), Vec::new()),
            };
            let local = |i: usize, j: usize| -> Option<usize> {
                let (i0, j0, wx, wy) = window?;
                (i >= i0 && j >= j0 && i < i0 + wx && j < j0 + wy).then(|| (i - i0) + wx * (j - j0))
            };
            let z = grid.origin[2] + spacing[2] * k as f64;
            let section = limb.at(z);
            for j in 0..ny {
                for i in 0..nx {
                    let v = i + nx * j;
                    let p = grid.point(i, j, k);
                    let h = spacing[0].min(spacing[1]);
                    let q = p.truncate();
                    let d = |inset: f64| ellipse_distance(q, section.centre, section.axes, inset);
                    let ds = if opts.limb { d(0.0) } else { f64::NEG_INFINITY };
                    let (soft_hu, soft_class) = if ds >= 0.5 * h {
                        // Wholly outside the skin.
                        (opts.air_hu, Tissue::Air)
                    } else if opts.limb {
                        let (df, dm) = (d(opts.skin_mm), d(opts.skin_mm + opts.fat_mm));
                        let (fs, ff, fm) = (
                            inside_share(ds, h),
                            inside_share(df, h),
                            inside_share(dm, h),
                        );
                        let hu = fm * opts.muscle_hu
                            + (ff - fm).max(0.0) * opts.fat_hu
                            + (fs - ff).max(0.0) * opts.skin_hu
                            + (1.0 - fs) * opts.air_hu;
                        let class = if dm < 0.0 {
                            Tissue::Muscle
                        } else if df < 0.0 {
                            Tissue::Fat
                        } else if ds < 0.0 {
                            Tissue::Skin
                        } else {
                            Tissue::Air
                        };
                        (hu, class)
                    } else {
                        (opts.muscle_hu, Tissue::Muscle)
                    };
                    let fb = cov.solid[at + v] as f64;
                    let fo = if displaced || cov.outer.is_empty() {
                        if marrow[at + v] { 1.0 } else { fb }
                    } else {
                        (cov.outer[at + v] as f64).max(fb)
                    };
                    let cortical = match local(i, j) {
                        Some(w) => {
                            d_out[w] <= opts.shell_mm as f32
                                || d_out[w] + d_canal[w] <= opts.wall_mm as f32
                        }
                        None => true,
                    };
                    let bone_hu = if fb > 0.0 {
                        if cortical {
                            model.cortical_hu(p)
                        } else {
                            model.cancellous_hu(p)
                        }
                    } else {
                        0.0
                    };
                    hu_k[v] =
                        (fb * bone_hu + (fo - fb) * opts.marrow_hu + (1.0 - fo) * soft_hu) as f32;
                    tissue_k[v] = if bone(v) {
                        if cortical {
                            Tissue::Cortical
                        } else {
                            Tissue::Cancellous
                        }
                    } else if marrow[at + v] {
                        Tissue::Marrow
                    } else {
                        soft_class
                    } as u8;
                }
            }
        });
    let slice_sigma = opts.slice_thickness() / (8.0f64 * 2f64.ln()).sqrt();
    blur(
        &mut hu,
        grid.dims,
        spacing,
        [opts.blur_mm, opts.blur_mm, slice_sigma.max(0.0)],
    );
    add_slice_noise(
        &mut hu,
        grid.dims,
        spacing,
        opts.noise_hu,
        opts.noise_grain_mm,
        crate::seeds::case_seed(seed, 3),
    );
    Ok(Ct {
        grid,
        labels: vol.labels,
        tissue,
        hu: hu
            .iter()
            .map(|h| h.round().clamp(i16::MIN as f32, i16::MAX as f32) as i16)
            .collect(),
    })
}

/// A slice of the CT as an 8-bit grey PNG, windowed to `window` (HU, low
/// and high), as a radiologist reads it: `axis` 2 an axial slice (the
/// patient's right on the image's left, anterior up), 1 a coronal slice
/// (right on the left, proximal up), 0 a sagittal slice (anterior on the
/// left, proximal up); `index` the slice along `axis`. Pixels are resampled
/// to square ones of the finer in-plane spacing (nearest voxel).
pub fn slice_png(ct: &Ct, axis: usize, index: usize, window: [f64; 2]) -> Vec<u8> {
    let [nx, ny, _] = ct.grid.dims;
    let sp = ct.grid.spacing;
    let at = |i: usize, j: usize, k: usize| ct.hu[i + nx * (j + ny * k)] as f64;
    // (columns, rows) axes: the voxel index each image pixel reads.
    let (cu, cv) = match axis {
        2 => (0, 1),
        1 => (0, 2),
        _ => (1, 2),
    };
    let (nu, nv) = (ct.grid.dims[cu], ct.grid.dims[cv]);
    let px = sp[cu].min(sp[cv]);
    let (w, h) = (
        ((nu as f64 * sp[cu]) / px).round().max(1.0) as usize,
        ((nv as f64 * sp[cv]) / px).round().max(1.0) as usize,
    );
    let index = index.min(ct.grid.dims[axis] - 1);
    let mut data = vec![0u8; w * h];
    for r in 0..h {
        for c in 0..w {
            // Right (+x) on the left, anterior (+y) and proximal (+z) up.
            let u = (((w - 1 - c) as f64 + 0.5) * px / sp[cu]) as usize;
            let v = (((h - 1 - r) as f64 + 0.5) * px / sp[cv]) as usize;
            let (u, v) = (u.min(nu - 1), v.min(nv - 1));
            let hu = match axis {
                2 => at(u, v, index),
                1 => at(u, index, v),
                _ => at(index, u, v),
            };
            let g = 255.0 * (hu - window[0]) / (window[1] - window[0]);
            data[c + w * r] = g.round().clamp(0.0, 255.0) as u8;
        }
    }
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, w as u32, h as u32);
        e.set_color(png::ColorType::Grayscale);
        e.set_depth(png::BitDepth::Eight);
        let mut wr = e.write_header().expect("PNG header to memory");
        wr.write_image_data(&data).expect("PNG data to memory");
    }
    out
}

/// The slices through the fracture: the axial slice where most voxels lie
/// next to a voxel of another fragment (the fracture; the volume's middle
/// when none), and the coronal and sagittal slices through the fragments'
/// voxels' centre: (axis, index) for [`slice_png`].
pub fn fracture_slices(ct: &Ct) -> [(usize, usize); 3] {
    let [nx, ny, nz] = ct.grid.dims;
    let plane = nx * ny;
    let mut per_slice = vec![0usize; nz];
    let (mut si, mut sj, mut n) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let v = i + nx * j + plane * k;
                let l = ct.labels[v];
                if l == 0 {
                    continue;
                }
                si += i as f64;
                sj += j as f64;
                n += 1.0;
                if i + 1 < nx && ct.labels[v + 1] != 0 && ct.labels[v + 1] != l
                    || j + 1 < ny && ct.labels[v + nx] != 0 && ct.labels[v + nx] != l
                    || k + 1 < nz && ct.labels[v + plane] != 0 && ct.labels[v + plane] != l
                {
                    per_slice[k] += 1;
                }
            }
        }
    }
    let k = match per_slice.iter().enumerate().max_by_key(|(_, c)| **c) {
        Some((k, c)) if *c > 0 => k,
        _ => nz / 2,
    };
    let (ci, cj) = if n > 0.0 {
        ((si / n).round() as usize, (sj / n).round() as usize)
    } else {
        (nx / 2, ny / 2)
    };
    [(2, k), (1, cj), (0, ci)]
}

/// The limb: its elliptical cross-section every millimetre along z.
struct Limb {
    z0: f64,
    sections: Vec<Section>,
}

impl Limb {
    /// From the bone's vertices in 1 mm slabs along z over `z_range`: each
    /// slab's box, its centre (of the posed fragments: the limb moves with
    /// them) and its half-extents (of the assembled bone: its girth)
    /// smoothed over ±10 mm,
    /// grown by the soft tissue (the muscle at mid-shaft `muscle_radii`
    /// bone radii, tapering to 35 % at the bone's ends, then fat and skin);
    /// slabs past the bone take the nearest slab's box. Then grown where a
    /// posed fragment would come within fat + skin + 3 mm of the skin.
    fn new(
        assembled: &[&Mesh],
        posed: &[&Mesh],
        z_range: (f64, f64),
        kind: BoneKind,
        opts: &VolumeOptions,
    ) -> Limb {
        type Box2 = (glam::DVec2, glam::DVec2);
        let (z0, z1) = z_range;
        let n = ((z1 - z0).ceil() as usize).max(1) + 1;
        let slab_boxes = |meshes: &[&Mesh]| {
            let mut b: Vec<Option<Box2>> = vec![None; n];
            for m in meshes {
                for p in &m.positions {
                    let s = ((p.z - z0).round().max(0.0) as usize).min(n - 1);
                    let q = p.truncate();
                    b[s] = Some(b[s].map_or((q, q), |(lo, hi)| (lo.min(q), hi.max(q))));
                }
            }
            b
        };
        let fill = |boxes: &[Option<Box2>]| -> Vec<Box2> {
            let with: Vec<usize> = (0..n).filter(|&s| boxes[s].is_some()).collect();
            let (first, last) = (with[0], *with.last().expect("a vertex"));
            (0..n)
                .map(|s| {
                    let s = s.clamp(first, last);
                    (0..n)
                        .flat_map(|d| [s.saturating_sub(d), (s + d).min(n - 1)])
                        .find_map(|q| boxes[q])
                        .expect("some slab has bone")
                })
                .collect()
        };
        let boxes = slab_boxes(assembled);
        let with_bone: Vec<usize> = (0..n).filter(|&s| boxes[s].is_some()).collect();
        let (first, last) = (with_bone[0], *with_bone.last().expect("a vertex"));
        let filled = fill(&boxes);
        // The limb follows the posed bone (the leg moves with its fragment)
        // and keeps the assembled bone's girth.
        let posed_boxes = slab_boxes(posed);
        let posed_filled = fill(&posed_boxes);
        // The bone's median half-width sets the muscle.
        let mut r: Vec<f64> = with_bone
            .iter()
            .filter_map(|&s| boxes[s])
            .map(|(lo, hi)| 0.25 * ((hi.x - lo.x) + (hi.y - lo.y)))
            .collect();
        r.sort_by(f64::total_cmp);
        let radius = r[r.len() / 2];
        let muscle = opts.muscle_radii.unwrap_or_else(|| muscle_radii(kind)) * radius;
        let (b0, b1) = (first as f64, last as f64);
        let pad = opts.fat_mm + opts.skin_mm + 3.0;
        let sections = (0..n)
            .map(|s| {
                let (mut c, mut h, mut k) = (glam::DVec2::ZERO, glam::DVec2::ZERO, 0.0);
                for d in -10isize..=10 {
                    let q = (s as isize + d).clamp(0, n as isize - 1) as usize;
                    let (lo, hi) = filled[q];
                    let (plo, phi) = posed_filled[q];
                    c += 0.5 * (plo + phi);
                    h += 0.5 * (hi - lo);
                    k += 1.0;
                }
                let (c, h) = (c / k, h / k);
                let u = ((s as f64 - b0) / (b1 - b0).max(1.0)).clamp(0.0, 1.0);
                let taper = 0.35 + 0.65 * (std::f64::consts::PI * u).sin();
                let soft = if opts.limb {
                    muscle * taper + opts.fat_mm + opts.skin_mm
                } else {
                    0.0
                };
                let mut axes = h + glam::DVec2::splat(soft);
                if let Some((lo, hi)) = posed_boxes[s] {
                    let need = (lo - c).abs().max((hi - c).abs()) + glam::DVec2::splat(pad);
                    axes = axes.max(need);
                }
                Section { centre: c, axes }
            })
            .collect();
        Limb { z0, sections }
    }

    /// The section at height `z` (mm), the nearest slab's.
    fn at(&self, z: f64) -> Section {
        let s = ((z - self.z0).round().max(0.0) as usize).min(self.sections.len() - 1);
        self.sections[s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ellipse_distance_is_radial() {
        let c = glam::DVec2::ZERO;
        let a = glam::DVec2::new(10.0, 5.0);
        assert!((ellipse_distance(glam::DVec2::new(12.0, 0.0), c, a, 0.0) - 2.0).abs() < 1e-12);
        assert!((ellipse_distance(glam::DVec2::new(0.0, 3.0), c, a, 0.0) + 2.0).abs() < 1e-12);
        assert!((ellipse_distance(glam::DVec2::new(0.0, 3.0), c, a, 1.0) + 1.0).abs() < 1e-12);
        assert_eq!(inside_share(-1.0, 0.5), 1.0);
        assert_eq!(inside_share(1.0, 0.5), 0.0);
        assert!((inside_share(0.0, 0.5) - 0.5).abs() < 1e-12);
    }
}
