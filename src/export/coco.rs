//! The radiographs of a dataset as COCO instance annotations, one file per
//! split (`coco/radiographs_<split>.json`), which detection and
//! segmentation trainers (pycocotools, detectron2, mmdetection) read as
//! they are: an image per case and view, an annotation per fragment with
//! its mask as uncompressed RLE, its box and area, and a category per
//! fragment role.

use super::CaseRecord;
use serde_json::{Value, json};

/// The categories: one per fragment role.
const CATEGORIES: [(u32, &str); 4] = [
    (1, "proximal"),
    (2, "distal"),
    (3, "wedge"),
    (4, "intermediate"),
];

/// The category of a fragment role's name (`proximal`, `distal`,
/// `wedge_0`, `intermediate_1`, …).
fn category(role: &str) -> u32 {
    CATEGORIES
        .iter()
        .find(|(_, name)| role == *name || role.starts_with(&format!("{name}_")))
        .map_or(0, |(id, _)| *id)
}

/// The COCO document of the ok cases of `records` whose split (`splits`, in
/// the same order) is `split`. Image ids count from 1 over the dataset's
/// cases and views in order (case id × 100 + view index + 1), annotation
/// ids likewise per mask, so a case's ids are the same in every file.
pub fn coco_radiographs(records: &[CaseRecord], splits: &[String], split: &str) -> Value {
    let mut images = Vec::new();
    let mut annotations = Vec::new();
    for (r, s) in records.iter().zip(splits) {
        if s != split || r.status != "ok" {
            continue;
        }
        let Some(vol) = &r.volume else { continue };
        for (vi, x) in vol.radiographs.iter().enumerate() {
            let image_id = r.case_id as u64 * 100 + vi as u64 + 1;
            images.push(json!({
                "id": image_id,
                "file_name": x.path,
                "width": x.pixels[0],
                "height": x.pixels[1],
                "case_id": r.case_id,
                "view": x.view,
                "ao_code": r.ao_code,
                "bone": r.bone.kind.name(),
                "projection": x.projection,
            }));
            for (mi, m) in x.masks.iter().enumerate() {
                if m.area == 0 {
                    continue;
                }
                annotations.push(json!({
                    "id": image_id * 100 + mi as u64 + 1,
                    "image_id": image_id,
                    "category_id": category(&m.role),
                    "segmentation": {"size": [x.pixels[1], x.pixels[0]], "counts": m.rle_counts},
                    "area": m.area,
                    "bbox": m.bbox,
                    "iscrowd": 0,
                    "fragment_id": m.fragment_id,
                    "mask_path": m.path,
                }));
            }
        }
    }
    json!({
        "info": {
            "description": "bonefrac radiographs: one instance per fragment",
            "version": env!("CARGO_PKG_VERSION"),
        },
        "images": images,
        "annotations": annotations,
        "categories": CATEGORIES
            .iter()
            .map(|(id, name)| json!({"id": id, "name": name, "supercategory": "bone fragment"}))
            .collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_map_to_categories() {
        assert_eq!(category("proximal"), 1);
        assert_eq!(category("distal"), 2);
        assert_eq!(category("wedge_0"), 3);
        assert_eq!(category("intermediate_12"), 4);
    }
}
