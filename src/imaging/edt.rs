//! Exact Euclidean distance transforms of 2D masks (Felzenszwalb &
//! Huttenlocher, "Distance transforms of sampled functions", Theory of
//! Computing 8, 2012): per row, then per column, the lower envelope of
//! parabolas. Anisotropic pixels.

/// Squared distances along one line: `f` the squared distances so far
/// (`f32::INFINITY` where none), `step` the pixel spacing along the line
/// (mm); written back into `f`. `v`, `z` and `out` are scratch buffers.
fn line(f: &mut [f32], step: f32, v: &mut Vec<usize>, z: &mut Vec<f32>, out: &mut Vec<f32>) {
    let n = f.len();
    v.clear();
    z.clear();
    out.clear();
    let s2 = step * step;
    // Positions in pixel units, the parabolas' spread scaled by step².
    let mut k: isize = -1;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            if k < 0 {
                k = 0;
                v.push(q);
                z.push(f32::NEG_INFINITY);
                break;
            }
            let p = v[k as usize];
            let (qf, pf) = (q as f32, p as f32);
            let s = ((f[q] + s2 * qf * qf) - (f[p] + s2 * pf * pf)) / (2.0 * s2 * (qf - pf));
            if s <= z[k as usize] {
                v.pop();
                z.pop();
                k -= 1;
                continue;
            }
            v.push(q);
            z.push(s);
            k += 1;
            break;
        }
    }
    if v.is_empty() {
        return;
    }
    z.push(f32::INFINITY);
    let mut j = 0;
    for q in 0..n {
        while z[j + 1] < q as f32 {
            j += 1;
        }
        let p = v[j];
        let d = (q as f32 - p as f32) * step;
        out.push(d * d + f[p]);
    }
    f.copy_from_slice(out);
}

/// The distance (mm) from each pixel of an `nx × ny` slice (x fastest, pixel
/// spacing `sx`, `sy` mm) to the nearest pixel where `feature` holds;
/// infinity where the slice has none.
pub(crate) fn distance_2d(feature: &[bool], nx: usize, ny: usize, sx: f32, sy: f32) -> Vec<f32> {
    let mut d: Vec<f32> = feature
        .iter()
        .map(|&f| if f { 0.0 } else { f32::INFINITY })
        .collect();
    let (mut v, mut z, mut out) = (Vec::new(), Vec::new(), Vec::new());
    for row in d.chunks_mut(nx) {
        line(row, sx, &mut v, &mut z, &mut out);
    }
    let mut col = vec![0f32; ny];
    for i in 0..nx {
        for j in 0..ny {
            col[j] = d[i + nx * j];
        }
        line(&mut col, sy, &mut v, &mut z, &mut out);
        for j in 0..ny {
            d[i + nx * j] = col[j].sqrt();
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against brute force on a random mask with anisotropic pixels.
    #[test]
    fn matches_brute_force() {
        let (nx, ny) = (23, 17);
        let (sx, sy) = (0.4f32, 1.0f32);
        let mut state = 12345u64;
        let feature: Vec<bool> = (0..nx * ny)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 33).is_multiple_of(29)
            })
            .collect();
        assert!(feature.iter().any(|f| *f));
        let d = distance_2d(&feature, nx, ny, sx, sy);
        for j in 0..ny {
            for i in 0..nx {
                let mut best = f32::INFINITY;
                for q in 0..ny {
                    for p in 0..nx {
                        if feature[p + nx * q] {
                            let dx = (i as f32 - p as f32) * sx;
                            let dy = (j as f32 - q as f32) * sy;
                            best = best.min((dx * dx + dy * dy).sqrt());
                        }
                    }
                }
                assert!(
                    (d[i + nx * j] - best).abs() < 1e-4,
                    "{i},{j}: {} vs {best}",
                    d[i + nx * j]
                );
            }
        }
        let none = distance_2d(&[false; 12], 4, 3, 1.0, 1.0);
        assert!(none.iter().all(|x| x.is_infinite()));
    }
}
