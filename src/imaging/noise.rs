//! The scanner's blur and noise on a volume of HU.
//!
//! - [`blur`]: a separable Gaussian, its own standard deviation per axis
//!   (the in-plane point spread and the slice sensitivity profile).
//! - [`add_slice_noise`]: in each axial slice, white Gaussian noise filtered
//!   by `G(σ) − G(2σ)` and scaled to the asked standard deviation. Its noise
//!   power spectrum is `NPS(f) ∝ (exp(−2π²σ²f²) − exp(−8π²σ²f²))²`, a
//!   band-pass that vanishes at f = 0 and peaks at
//!   `f* = sqrt(ln 4 / (6π²σ²))` (0.54 mm⁻¹ for σ = 0.35 mm), the shape of a
//!   filtered back-projection's ramp-filtered noise. Slices are independent
//!   (as in axial reconstruction); each draws from its own stream, so the
//!   noise does not depend on the thread count.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// A normalised Gaussian kernel of `sigma` pixels (radius 3σ, at least 1).
fn kernel(sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as isize;
    let k: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter().map(|x| (x / s) as f32).collect()
}

/// `dst[i] = Σ_t k[t] · src[clamp(i + t − r)]` along one contiguous row (`k`
/// odd, r its half-width): clamped at the ends, straight in the interior.
fn convolve_row(src: &[f32], dst: &mut [f32], k: &[f32]) {
    let n = src.len();
    let r = k.len() / 2;
    let at = |i: isize| src[i.clamp(0, n as isize - 1) as usize];
    for i in 0..n {
        if i >= r && i + r < n {
            let w = &src[i - r..i + r + 1];
            dst[i] = w.iter().zip(k).map(|(x, c)| x * c).sum();
        } else {
            dst[i] = k
                .iter()
                .enumerate()
                .map(|(t, c)| c * at(i as isize + t as isize - r as isize))
                .sum();
        }
    }
}

/// `dst = Σ_t k[t] · line(clamp(j + t − r))` for every line j of `src`
/// (`lines` of `len` contiguous values): a convolution across lines, as
/// row-wise multiply-adds.
fn convolve_lines(src: &[f32], dst: &mut [f32], len: usize, k: &[f32]) {
    let lines = src.len() / len;
    let r = k.len() / 2;
    for (j, out) in dst.chunks_mut(len).enumerate() {
        out.fill(0.0);
        for (t, c) in k.iter().enumerate() {
            let q = (j as isize + t as isize - r as isize).clamp(0, lines as isize - 1) as usize;
            for (o, x) in out.iter_mut().zip(&src[q * len..(q + 1) * len]) {
                *o += c * x;
            }
        }
    }
}

/// Convolve `v` (x fastest) along `axis` with `k`, clamped at the borders.
fn convolve_axis(v: &mut [f32], dims: [usize; 3], axis: usize, k: &[f32]) {
    let [nx, ny, _] = dims;
    match axis {
        0 => v.par_chunks_mut(nx).for_each(|row| {
            let src = row.to_vec();
            convolve_row(&src, row, k);
        }),
        1 => v.par_chunks_mut(nx * ny).for_each(|slice| {
            let src = slice.to_vec();
            convolve_lines(&src, slice, nx, k);
        }),
        _ => {
            // Planes from the original planes: one copy of the volume.
            let src = v.to_vec();
            let plane = nx * ny;
            let planes = src.len() / plane;
            let r = k.len() / 2;
            v.par_chunks_mut(plane).enumerate().for_each(|(p, out)| {
                out.fill(0.0);
                for (t, c) in k.iter().enumerate() {
                    let q = (p as isize + t as isize - r as isize).clamp(0, planes as isize - 1)
                        as usize;
                    for (o, x) in out.iter_mut().zip(&src[q * plane..(q + 1) * plane]) {
                        *o += c * x;
                    }
                }
            });
        }
    }
}

/// Blur `v` (x fastest) by a Gaussian of standard deviation `sigma_mm` per
/// axis over voxels of `spacing` mm; an axis whose σ is under a twentieth
/// of a voxel is left alone.
pub(crate) fn blur(v: &mut [f32], dims: [usize; 3], spacing: [f64; 3], sigma_mm: [f64; 3]) {
    for axis in 0..3 {
        let s = sigma_mm[axis] / spacing[axis];
        if s > 0.05 && dims[axis] > 1 {
            convolve_axis(v, dims, axis, &kernel(s));
        }
    }
}

/// Add to every axial slice (constant k) of `v` noise of standard deviation
/// `sd` (HU) and grain `sigma_mm` (see the module), slice k drawn from the
/// stream `(seed, k)`.
pub(crate) fn add_slice_noise(
    v: &mut [f32],
    dims: [usize; 3],
    spacing: [f64; 3],
    sd: f64,
    sigma_mm: f64,
    seed: u64,
) {
    let [nx, ny, _] = dims;
    if sd <= 0.0 || nx * ny == 0 {
        return;
    }
    let sigma = [sigma_mm / spacing[0], sigma_mm / spacing[1]];
    let k1 = [kernel(sigma[0]), kernel(sigma[1])];
    let k2 = [kernel(2.0 * sigma[0]), kernel(2.0 * sigma[1])];
    // The filter's gain on white noise: the 2D kernel G(σ) − G(2σ), squared, summed.
    let at = |k: &[f32], i: isize| {
        let r = (k.len() / 2) as isize;
        if (i + r) >= 0 && ((i + r) as usize) < k.len() {
            k[(i + r) as usize]
        } else {
            0.0
        }
    };
    let rx = (k2[0].len() / 2) as isize;
    let ry = (k2[1].len() / 2) as isize;
    let mut gain = 0.0f64;
    for j in -ry..=ry {
        for i in -rx..=rx {
            let d = at(&k1[0], i) * at(&k1[1], j) - at(&k2[0], i) * at(&k2[1], j);
            gain += (d as f64) * (d as f64);
        }
    }
    let scale = (sd / gain.sqrt().max(1e-12)) as f32;
    v.par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(k, slice)| {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(crate::seeds::case_seed(seed, k as u64));
            let white: Vec<f32> = (0..nx * ny)
                .map(|_| StandardNormal.sample(&mut rng))
                .collect();
            // a = G(σ) * white, b = G(2σ) * white: rows, then across rows.
            let mut tmp = vec![0f32; nx * ny];
            let mut a = vec![0f32; nx * ny];
            let mut b = vec![0f32; nx * ny];
            for (kx, ky, out) in [(&k1[0], &k1[1], &mut a), (&k2[0], &k2[1], &mut b)] {
                for (src, dst) in white.chunks(nx).zip(tmp.chunks_mut(nx)) {
                    convolve_row(src, dst, kx);
                }
                convolve_lines(&tmp, out, nx, ky);
            }
            for ((x, p), q) in slice.iter_mut().zip(&a).zip(&b) {
                *x += scale * (p - q);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The noise has the asked standard deviation, no mean, no correlation
    /// between slices, and its spectrum peaks where the module says.
    #[test]
    fn noise_has_its_sd_and_its_peak() {
        let dims = [128, 128, 4];
        let spacing = [0.5, 0.5, 1.0];
        let mut v = vec![0f32; dims.iter().product()];
        add_slice_noise(&mut v, dims, spacing, 20.0, 0.35, 7);
        // Away from the borders (clamped there).
        let mut inner = Vec::new();
        for k in 0..4 {
            for j in 16..112 {
                for i in 16..112 {
                    inner.push(v[i + 128 * (j + 128 * k)] as f64);
                }
            }
        }
        let n = inner.len() as f64;
        let mean = inner.iter().sum::<f64>() / n;
        let sd = (inner.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(mean.abs() < 1.0, "mean {mean}");
        assert!((sd - 20.0).abs() < 1.0, "sd {sd}");
        // Neighbouring pixels are correlated in-plane, slices are not.
        let corr = |di: usize, dk: usize| {
            let mut s = 0.0;
            let mut c = 0;
            for k in 0..4 - dk {
                for j in 16..112 {
                    for i in 16..112 - di {
                        s += v[i + 128 * (j + 128 * k)] as f64
                            * v[i + di + 128 * (j + 128 * (k + dk))] as f64;
                        c += 1;
                    }
                }
            }
            s / c as f64 / (sd * sd)
        };
        assert!(corr(0, 1).abs() < 0.05, "slices {}", corr(0, 1));
        assert!(corr(1, 0) > 0.2, "in-plane {}", corr(1, 0));
        // The peak of the radial spectrum along x, from the autocorrelation:
        // a band-pass is negatively correlated a few pixels away.
        let far = (2..8).map(|d| corr(d, 0)).fold(f64::INFINITY, f64::min);
        assert!(far < -0.05, "no negative lobe: {far}");
        // Reproducible.
        let mut w = vec![0f32; v.len()];
        add_slice_noise(&mut w, dims, spacing, 20.0, 0.35, 7);
        assert_eq!(v, w);
    }

    #[test]
    fn blur_keeps_the_mean() {
        let dims = [9, 9, 9];
        let mut v = vec![0f32; 729];
        v[4 + 9 * (4 + 9 * 4)] = 1.0;
        blur(&mut v, dims, [0.5; 3], [0.5, 0.5, 0.5]);
        let s: f32 = v.iter().sum();
        assert!((s - 1.0).abs() < 1e-4);
        assert!(v[4 + 9 * (4 + 9 * 4)] < 0.2);
    }
}
