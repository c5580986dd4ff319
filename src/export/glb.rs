//! GLB (binary glTF 2.0) fragment meshes, written by hand: a 12-byte header,
//! a JSON chunk and a BIN chunk.
//!
//! glTF has no per-face attributes, so each face label becomes its own
//! primitive (triangles, `u32` indices) sharing one `f32` POSITION accessor;
//! each primitive's material is named after the label (`outer_cortex`,
//! `canal`, `fracture`) and its `extras` hold `{"label": name, "code": n}`.
//! Positions are in millimetres, as in the PLY; the node carries a scale of
//! 0.001 so viewers show the fragment in metres, glTF's unit.

use crate::mesh::{Label, Mesh};
use serde_json::json;

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

fn colour(label: Label) -> [f64; 4] {
    match label {
        Label::OuterCortex => [0.89, 0.85, 0.76, 1.0],
        Label::Canal => [0.75, 0.45, 0.40, 1.0],
        Label::Fracture => [0.85, 0.25, 0.20, 1.0],
        Label::Unlabelled => [0.5, 0.5, 0.5, 1.0],
    }
}

/// A GLB could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("GLB '{name}': encoding the glTF JSON chunk")]
pub struct GlbError {
    /// The mesh's name.
    pub name: String,
    /// Why.
    #[source]
    pub source: serde_json::Error,
}

/// Encode `mesh` as GLB, the mesh and node named `name`: one primitive per
/// face label present (in label-code order), positions as `f32`.
pub fn glb_bytes(mesh: &Mesh, name: &str) -> Result<Vec<u8>, GlbError> {
    let mut bin: Vec<u8> =
        Vec::with_capacity(mesh.positions.len() * 12 + mesh.triangles.len() * 12);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for (k, c) in p.as_vec3().to_array().into_iter().enumerate() {
            lo[k] = lo[k].min(c);
            hi[k] = hi[k].max(c);
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let mut views = vec![json!({
        "buffer": 0, "byteOffset": 0, "byteLength": bin.len(), "target": ARRAY_BUFFER
    })];
    let mut accessors = vec![json!({
        "bufferView": 0, "componentType": FLOAT, "count": mesh.positions.len(), "type": "VEC3",
        "min": lo, "max": hi
    })];
    let mut materials = Vec::new();
    let mut primitives = Vec::new();
    for label in Label::ALL {
        let faces: Vec<usize> = (0..mesh.triangles.len())
            .filter(|&f| mesh.labels.get(f) == Some(&label))
            .collect();
        if faces.is_empty() {
            continue;
        }
        let offset = bin.len();
        for &f in &faces {
            for i in mesh.triangles[f] {
                bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        views.push(json!({
            "buffer": 0, "byteOffset": offset, "byteLength": bin.len() - offset,
            "target": ELEMENT_ARRAY_BUFFER
        }));
        accessors.push(json!({
            "bufferView": views.len() - 1, "componentType": UNSIGNED_INT,
            "count": faces.len() * 3, "type": "SCALAR"
        }));
        materials.push(json!({
            "name": label.name(),
            "pbrMetallicRoughness": { "baseColorFactor": colour(label), "metallicFactor": 0.0, "roughnessFactor": 0.8 }
        }));
        primitives.push(json!({
            "attributes": { "POSITION": 0 },
            "indices": accessors.len() - 1,
            "material": materials.len() - 1,
            "mode": 4,
            "extras": { "label": label.name(), "code": label.code() }
        }));
    }
    let mut node = json!({ "name": name, "scale": [0.001, 0.001, 0.001] });
    let mut doc = json!({
        "asset": { "version": "2.0", "generator": format!("bonefrac {}", env!("CARGO_PKG_VERSION")) },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "buffers": [{ "byteLength": bin.len() }],
    });
    // glTF forbids empty accessors: an empty mesh is a node without a mesh.
    if !mesh.positions.is_empty() && !primitives.is_empty() {
        node["mesh"] = json!(0);
        doc["meshes"] = json!([{ "name": name, "primitives": primitives }]);
        doc["materials"] = json!(materials);
        doc["accessors"] = json!(accessors);
        doc["bufferViews"] = json!(views);
    }
    if bin.is_empty() {
        if let Some(o) = doc.as_object_mut() {
            o.remove("buffers");
        }
    }
    doc["nodes"] = json!([node]);
    let mut text = serde_json::to_vec(&doc).map_err(|source| GlbError {
        name: name.to_string(),
        source,
    })?;
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + text.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(GLB_MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&text);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&bin);
    }
    Ok(out)
}
