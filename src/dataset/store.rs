//! The case folders on the disk: written to a temporary folder and renamed into place; stale and temporary folders removed.

use super::journal::{FileEntry, file_entry};
use crate::fsutil::sync_dir;
use std::collections::BTreeSet;
use std::io::Write;
use std::path::Path;

use super::case_output::*;
use super::*;

/// Write a case folder: every file into `cases/.case_NNNNNN.tmp-PID`,
/// then the folder renamed into place (replacing an older one); with `fsync`
/// every file and both folders are flushed to the disk first. Returns the
/// journal's file entries, sorted by path.
pub(crate) fn write_case_dir(
    root: &Path,
    case_id: u32,
    files: &[(String, Vec<u8>)],
    fsync: bool,
) -> Result<Vec<FileEntry>, RunError> {
    let cases = root.join("cases");
    let name = case_name(case_id);
    let pid = std::process::id();
    let tmp = cases.join(format!(".{name}.tmp-{pid}"));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir(&tmp).map_err(|e| werr(&tmp, e))?;
    for (file, bytes) in files {
        let p = tmp.join(file);
        (|| -> std::io::Result<()> {
            let mut f = std::fs::File::create(&p)?;
            f.write_all(bytes)?;
            if fsync { f.sync_all() } else { Ok(()) }
        })()
        .map_err(|e| {
            // A full disk or a vanished folder: take the partial folder
            // away now rather than leave it to the next run's clean-up.
            let _ = std::fs::remove_dir_all(&tmp);
            werr(&p, e)
        })?;
    }
    if fsync {
        sync_dir(&tmp).map_err(|e| werr(&tmp, e))?;
    }
    let fin = cases.join(&name);
    if fin.exists() {
        let old = cases.join(format!(".{name}.old-{pid}"));
        let _ = std::fs::remove_dir_all(&old);
        std::fs::rename(&fin, &old).map_err(|e| werr(&fin, e))?;
        std::fs::rename(&tmp, &fin).map_err(|e| werr(&fin, e))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(&tmp, &fin).map_err(|e| werr(&fin, e))?;
    }
    if fsync {
        sync_dir(&cases).map_err(|e| werr(&cases, e))?;
    }
    let mut entries: Vec<FileEntry> = files
        .iter()
        .map(|(f, b)| file_entry(format!("cases/{name}/{f}"), b))
        .collect();
    entries.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(entries)
}

/// Remove the temporary files (`.NAME.tmp-PID`, `.NAME.old-PID`) a killed run
/// left in the derived-file folders of `root`. Only called under the lock.
pub(crate) fn clean_temporaries(root: &Path) {
    for dir in [
        root.to_path_buf(),
        root.join("splits"),
        root.join("bones"),
        root.join("assembly"),
        root.join("stats"),
    ] {
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && (name.contains(".tmp-") || name.contains(".old-")) {
                let p = e.path();
                let _ = if p.is_dir() {
                    std::fs::remove_dir_all(&p)
                } else {
                    std::fs::remove_file(&p)
                };
            }
        }
    }
}

/// Remove what a killed run left in `cases/` (temporary and old folders) and
/// case folders outside `keep`, and the temporaries of the derived files.
pub(crate) fn clean_cases_dir(root: &Path, keep: &BTreeSet<u32>) -> Result<(), RunError> {
    clean_temporaries(root);
    let cases = root.join("cases");
    let rd = match std::fs::read_dir(&cases) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(werr(&cases, e)),
    };
    for e in rd {
        let e = e.map_err(|e| werr(&cases, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let stale = if name.starts_with(".case_") {
            true
        } else if let Some(n) = name.strip_prefix("case_") {
            n.parse::<u32>()
                .map(|i| !keep.contains(&i))
                .unwrap_or(false)
        } else {
            false
        };
        if stale {
            let p = e.path();
            let r = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            r.map_err(|e| werr(&p, e))?;
        }
    }
    Ok(())
}
