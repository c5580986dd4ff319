//! Assemble the fragments: the untouched prefix and suffix of the sorted
//! bone in bulk, the zone face by face, each band given to its two
//! fragments (reversed for one).

use super::index::AxisIndex;
use super::{Fragment, Shells, ZoneRange};
use crate::mesh::{Label, Mesh};
use crate::pattern::Pattern;

/// The fragments, in region order: the proximal one from the sorted faces
/// `..fp` and the distal one from `fq..` and the `straddlers` (prefix sums
/// for their volumes and areas), then every shell's cut zone faces by
/// region and every band in `bands` ((forward region, other region,
/// triangles)) twice. `positions` are the zone-local vertices (mm): the
/// zone's, then the ones the cut and the surfaces created.
pub(super) fn assemble(
    idx: &AxisIndex,
    pattern: &Pattern,
    range: &ZoneRange,
    straddlers: &[usize],
    shells: &Shells,
    bands: &[(u32, u32, Vec<[u32; 3]>)],
    positions: &[glam::DVec3],
) -> Vec<Fragment> {
    let np = positions.len();
    let mut builders: Vec<FragmentBuilder> = Vec::with_capacity(pattern.regions.len());
    builders.push(FragmentBuilder::proximal(
        idx, range.fp, range.zlo, np, positions,
    ));
    builders.push(FragmentBuilder::distal(
        idx, range.fq, range.zlo, range.zhi, straddlers, np, positions,
    ));
    for ri in 2..pattern.regions.len() {
        builders.push(FragmentBuilder::new(ri as u16, np, 1024, idx.origin));
    }
    for (cut, label) in [
        (&shells.outer, Label::OuterCortex),
        (&shells.inner, Label::Canal),
    ] {
        for &(t, reg) in &cut.faces {
            builders[reg as usize].add(t, label, positions);
        }
    }
    for (fwd, other, tris) in bands {
        for t in tris {
            builders[*fwd as usize].add([t[0], t[2], t[1]], Label::Fracture, positions);
            builders[*other as usize].add(*t, Label::Fracture, positions);
        }
    }
    let mut fragments = Vec::with_capacity(pattern.regions.len());
    for (b, region) in builders.into_iter().zip(&pattern.regions) {
        let (region_id, volume, areas, mesh) = b.finish();
        fragments.push(Fragment {
            region: region_id,
            role: region.role,
            mesh,
            volume,
            areas,
        });
    }
    fragments
}

/// One fragment's mesh as it is assembled from zone-local vertex ids, with
/// its volume (about the index's origin) and areas accumulated on the way.
struct FragmentBuilder {
    id: u16,
    mesh: Mesh,
    /// Zone-local vertex id → fragment-local id (`u32::MAX` when not yet used).
    remap: Vec<u32>,
    origin: glam::DVec3,
    volume6: f64,
    areas: [f64; 4],
}

impl FragmentBuilder {
    /// An empty fragment `id` over `n_local` zone-local vertices, room for
    /// about `faces_hint` faces; volumes about `origin` (mm).
    fn new(id: u16, n_local: usize, faces_hint: usize, origin: glam::DVec3) -> FragmentBuilder {
        FragmentBuilder {
            id,
            mesh: Mesh {
                positions: Vec::with_capacity(faces_hint / 2 + 16),
                triangles: Vec::with_capacity(faces_hint),
                labels: Vec::with_capacity(faces_hint),
                fragments: Vec::with_capacity(faces_hint),
            },
            remap: vec![u32::MAX; n_local],
            origin,
            volume6: 0.0,
            areas: [0.0; 4],
        }
    }

    /// The proximal fragment's untouched part: sorted faces `..fp`, whose
    /// vertices are the sorted vertices `..zlo` and some zone vertices.
    fn proximal(
        idx: &AxisIndex,
        fp: usize,
        zlo: usize,
        n_local: usize,
        local: &[glam::DVec3],
    ) -> FragmentBuilder {
        let mut b = FragmentBuilder::new(0, n_local, 0, idx.origin);
        let extra = 1024 + n_local / 4;
        b.mesh.positions.reserve_exact(zlo + extra);
        b.mesh
            .positions
            .extend_from_slice(&idx.mesh.positions[..zlo]);
        b.mesh.triangles.reserve_exact(fp + 2 * extra);
        let z = zlo as u32;
        for t in &idx.mesh.triangles[..fp] {
            let lt = t.map(|g| if g < z { g } else { b.vertex(g - z, local) });
            b.mesh.triangles.push(lt);
        }
        b.bulk_labels(&idx.mesh.labels[..fp], extra);
        b.volume6 = idx.volume6[fp];
        b.areas[Label::OuterCortex.code() as usize] = idx.area[0][fp];
        b.areas[Label::Canal.code() as usize] = idx.area[1][fp];
        b
    }

    /// The distal fragment's untouched part: sorted faces `fq..`, whose
    /// vertices are the sorted vertices `zhi..`, and the faces `straddlers`
    /// between the prefix and the suffix that reach past the zone.
    fn distal(
        idx: &AxisIndex,
        fq: usize,
        zlo: usize,
        zhi: usize,
        straddlers: &[usize],
        n_local: usize,
        local: &[glam::DVec3],
    ) -> FragmentBuilder {
        let mut b = FragmentBuilder::new(1, n_local, 0, idx.origin);
        let nf = idx.mesh.triangles.len();
        let extra = 1024 + n_local / 4 + straddlers.len();
        b.mesh
            .positions
            .reserve_exact(idx.mesh.positions.len() - zhi + extra);
        b.mesh
            .positions
            .extend_from_slice(&idx.mesh.positions[zhi..]);
        b.mesh.triangles.reserve_exact(nf - fq + 2 * extra);
        let h = zhi as u32;
        b.mesh
            .triangles
            .extend(idx.mesh.triangles[fq..].iter().map(|t| t.map(|g| g - h)));
        b.bulk_labels(&idx.mesh.labels[fq..], extra);
        b.volume6 = idx.volume6[nf] - idx.volume6[fq];
        b.areas[Label::OuterCortex.code() as usize] = idx.area[0][nf] - idx.area[0][fq];
        b.areas[Label::Canal.code() as usize] = idx.area[1][nf] - idx.area[1][fq];
        let z = zlo as u32;
        for &f in straddlers {
            let t = idx.mesh.triangles[f];
            let lt = t.map(|g| {
                if g >= h {
                    g - h
                } else {
                    b.vertex(g - z, local)
                }
            });
            let p = t.map(|g| idx.mesh.positions[g as usize]);
            b.face(lt, idx.mesh.labels[f], p);
        }
        b
    }

    /// Copy the labels of the bulk faces (and the fragment id for each),
    /// with room for `extra` more faces twice over.
    fn bulk_labels(&mut self, labels: &[Label], extra: usize) {
        self.mesh.labels.reserve_exact(labels.len() + 2 * extra);
        self.mesh.labels.extend_from_slice(labels);
        self.mesh.fragments.reserve_exact(labels.len() + 2 * extra);
        self.mesh.fragments.resize(labels.len(), self.id);
    }

    /// The fragment-local id of zone-local vertex `z`, added on first use.
    #[inline]
    fn vertex(&mut self, z: u32, local: &[glam::DVec3]) -> u32 {
        let slot = &mut self.remap[z as usize];
        if *slot == u32::MAX {
            *slot = self.mesh.positions.len() as u32;
            self.mesh.positions.push(local[z as usize]);
        }
        *slot
    }

    /// Add the face `t` of zone-local ids.
    fn add(&mut self, t: [u32; 3], label: Label, local: &[glam::DVec3]) {
        let lt = t.map(|z| self.vertex(z, local));
        self.face(lt, label, t.map(|z| local[z as usize]));
    }

    /// Push the face `lt` (fragment-local ids) with corner positions `p`.
    fn face(&mut self, lt: [u32; 3], label: Label, p: [glam::DVec3; 3]) {
        self.volume6 += crate::mesh::volume6_term(p, self.origin);
        self.areas[label.code() as usize] += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
        self.mesh.triangles.push(lt);
        self.mesh.labels.push(label);
        self.mesh.fragments.push(self.id);
    }

    /// (region id, volume mm³, areas mm² by label, mesh).
    fn finish(self) -> (u32, f64, [f64; 4], Mesh) {
        (self.id as u32, self.volume6 / 6.0, self.areas, self.mesh)
    }
}
