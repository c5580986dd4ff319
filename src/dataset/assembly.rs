//! The fracture-assembly layout: `assembly/case_NNNNNN/piece_K.<ext>` (hard links) and its split lists.

use crate::export::CaseRecord;
use crate::fsutil::write_if_changed;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::case_output::*;
use super::*;

/// Same file (hard link) check.
pub(crate) fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        false
    }
}

/// The fracture-assembly layout: `assembly/case_NNNNNN/piece_K.<ext>` (hard
/// links to the fragment meshes, already in assembled pose; copies where links
/// fail) and `assembly/{train,val,test}.txt` listing the folders.
pub(crate) fn write_assembly(
    out: &Path,
    records: &[CaseRecord],
    splits: &[String],
    fsync: bool,
) -> Result<(), RunError> {
    let ad = out.join("assembly");
    std::fs::create_dir_all(&ad).map_err(|e| werr(&ad, e))?;
    let mut want = BTreeSet::new();
    for r in records.iter().filter(|r| r.status == "ok") {
        let name = case_name(r.case_id);
        want.insert(name.clone());
        let pieces: Vec<(String, PathBuf)> = r
            .fragments
            .iter()
            .enumerate()
            .filter_map(|(k, f)| {
                // OBJ when written (what most assembly loaders read), else the first format.
                let obj = f.files.iter().find(|p| p.ends_with(".obj"));
                obj.or(f.files.first()).map(|src| (src, k))
            })
            .map(|(src, k)| {
                let path = out.join(src);
                let ext = Path::new(src)
                    .extension()
                    .map(|e| e.to_string_lossy().into_owned())
                    .ok_or_else(|| {
                        werr(&path, "a fragment mesh without an extension in case.json")
                    })?;
                Ok((format!("piece_{k}.{ext}"), path))
            })
            .collect::<Result<_, RunError>>()?;
        let dir = ad.join(&name);
        let current = std::fs::read_dir(&dir)
            .map(|rd| rd.count() == pieces.len())
            .unwrap_or(false)
            && pieces.iter().all(|(p, src)| same_file(&dir.join(p), src));
        if current {
            continue;
        }
        let tmp = ad.join(format!(".{name}.tmp-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp).map_err(|e| werr(&tmp, e))?;
        for (p, src) in &pieces {
            let dst = tmp.join(p);
            if std::fs::hard_link(src, &dst).is_err() {
                std::fs::copy(src, &dst).map_err(|e| werr(&dst, e))?;
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::rename(&tmp, &dir).map_err(|e| werr(&dir, e))?;
    }
    for e in std::fs::read_dir(&ad).map_err(|e| werr(&ad, e))?.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if e.path().is_dir() && !want.contains(&n) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    for name in ["train", "val", "test"] {
        let text: String = records
            .iter()
            .zip(splits)
            .filter(|(_, s)| *s == name)
            .map(|(r, _)| format!("{}\n", case_name(r.case_id)))
            .collect();
        let p = ad.join(format!("{name}.txt"));
        write_if_changed(&p, text.as_bytes(), fsync).map_err(|e| werr(&p, e))?;
    }
    Ok(())
}
