//! Check the picked component as a solid, or repair it (`--repair`): drop
//! degenerate and duplicate faces, make the winding consistent, point it
//! outwards.

use super::ImportError;
use crate::mesh::{
    CheckOptions, Mesh, MeshReport, check_connected_mesh, check_mesh, signed_volume,
};
use std::collections::HashMap;
use std::path::Path;

/// Make the winding consistent by flood fill over manifold edges. Returns
/// how many faces were flipped.
fn orient_consistently(mesh: &mut Mesh) -> usize {
    let n = mesh.triangles.len();
    let mut edge_faces: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edge_faces.entry((a.min(b), a.max(b))).or_default().push(f);
        }
    }
    let mut done = vec![false; n];
    let mut flipped = 0;
    for s in 0..n {
        if done[s] {
            continue;
        }
        done[s] = true;
        let mut stack = vec![s];
        while let Some(f) = stack.pop() {
            let t = mesh.triangles[f];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if let Some(fs) = edge_faces.get(&(a.min(b), a.max(b))) {
                    if fs.len() != 2 {
                        continue;
                    }
                    let g = if fs[0] == f { fs[1] } else { fs[0] };
                    if done[g] {
                        continue;
                    }
                    let u = mesh.triangles[g];
                    let same = (0..3).any(|i| u[i] == a && u[(i + 1) % 3] == b);
                    if same {
                        mesh.triangles[g].swap(1, 2);
                        flipped += 1;
                    }
                    done[g] = true;
                    stack.push(g);
                }
            }
        }
    }
    flipped
}

/// Drop faces of (nearly) zero area (10× the check's degenerate fraction of
/// the squared diagonal) and faces repeating another's vertices; what was
/// dropped is added to `repairs`.
fn drop_bad_faces(mesh: &mut Mesh, repairs: &mut Vec<String>) {
    let diag2 = mesh
        .bounding_box()
        .map(|(lo, hi)| (hi - lo).length_squared())
        .unwrap_or(0.0);
    let min_area = CheckOptions::default().degenerate_area_fraction * diag2 * 10.0;
    let mut seen = std::collections::HashSet::new();
    let (mut degen, mut dup) = (0, 0);
    let keep: Vec<bool> = (0..mesh.triangles.len())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            if crate::mesh::triangle_area(a, b, c) <= min_area {
                degen += 1;
                return false;
            }
            let mut k = mesh.triangles[f];
            k.sort_unstable();
            if !seen.insert(k) {
                dup += 1;
                return false;
            }
            true
        })
        .collect();
    if degen + dup > 0 {
        *mesh = mesh.select_faces(|f| keep[f]);
    }
    if degen > 0 {
        repairs.push(format!("dropped {degen} degenerate face(s)"));
    }
    if dup > 0 {
        repairs.push(format!("dropped {dup} duplicate face(s)"));
    }
}

/// Check `mesh` (one connected component, as `weld::pick_component` and
/// `layers::split_layers` give) as a solid (`report`: its check when
/// already made); when it is not one, fail, or with `repair` fix what can
/// be fixed (adding what was done to `repairs`) and check again. Returns
/// whether it was repaired.
pub(super) fn check_or_repair(
    mesh: &mut Mesh,
    path: &Path,
    repair: bool,
    repairs: &mut Vec<String>,
    report: Option<MeshReport>,
) -> Result<bool, ImportError> {
    let report = report.unwrap_or_else(|| check_connected_mesh(mesh, &CheckOptions::default()));
    if report.is_valid() {
        return Ok(false);
    }
    if !repair {
        return Err(ImportError::Invalid {
            path: path.to_path_buf(),
            problems: report.problems,
            repaired: false,
        });
    }
    drop_bad_faces(mesh, repairs);
    let flipped = orient_consistently(mesh);
    if flipped > 0 {
        repairs.push(format!("flipped {flipped} face(s) to a consistent winding"));
    }
    if signed_volume(mesh) < 0.0 {
        mesh.flip();
        repairs.push("reversed every face (the surface pointed inwards)".into());
    }
    let again = check_mesh(mesh, &CheckOptions::default());
    if !again.is_valid() {
        return Err(ImportError::Invalid {
            path: path.to_path_buf(),
            problems: again.problems,
            repaired: true,
        });
    }
    Ok(true)
}
