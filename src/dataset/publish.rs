//! Publication of dataset snapshots: every `generate` and `merge` writes a new
//! version beside the dataset folder and publishes it with one atomic rename
//! of the `DIR` symbolic link, so readers see one complete snapshot or the
//! previous one, never a mix.
//!
//! ```text
//! PARENT/NAME                  -> .NAME.versions/v000007   (relative symlink; the path the user gave)
//! PARENT/.NAME.versions/
//!   .lock                      one writer (generate, merge, prune) at a time
//!   v000006/ v000007/          complete snapshots: nothing in them is modified after publication
//!   staging/                   the run in progress; a killed (requeued) run resumes it
//! ```
//!
//! A new version starts as hard links to the files of the current one
//! (`cases/`, `bones/`, `assembly/`, the manifests; the journal is copied):
//! a case whose inputs did not change is shared between versions, not copied.
//! Everything the run then writes goes through a temporary name and a rename
//! ([`crate::fsutil`], the case folders of `store`), which replaces the link
//! in the new version and never touches the inode the older versions share.
//!
//! A reader pins a version by resolving `DIR` once (`realpath DIR`,
//! `os.path.realpath`, [`pin`]) and reading every file under the resolved
//! folder; that folder stays as it is until [`prune`] removes it.

use crate::fsutil::{DirLock, lock_dir, sync_dir};
use serde::Serialize;
use std::path::{Path, PathBuf};

use super::*;

/// The name of the folder a run writes before it is published.
pub const STAGING: &str = "staging";

/// Where a dataset's versions live: `PARENT/.NAME.versions` for `PARENT/NAME`.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    /// The dataset path as given (made absolute): the published symlink.
    pub out: PathBuf,
    /// Its parent folder.
    pub parent: PathBuf,
    /// `.NAME.versions`.
    pub versions_name: String,
    /// `PARENT/.NAME.versions`.
    pub versions: PathBuf,
}

impl Layout {
    /// The layout of the dataset at `out`. A symbolic link at `out` that is
    /// not one of ours (a dataset kept on another disk) is followed.
    pub fn of(out: &Path) -> Result<Layout, RunError> {
        let mut out = std::path::absolute(out).map_err(|e| werr(out, e))?;
        // `data/` names the link itself, not the folder it points to (a
        // trailing slash would make the system follow the link).
        if let (Some(parent), Some(name)) = (out.parent(), out.file_name()) {
            out = parent.join(name);
        }
        if let Ok(meta) = std::fs::symlink_metadata(&out)
            && meta.file_type().is_symlink()
            && Layout::plain(&out)?.published_version().is_none()
        {
            out = std::fs::canonicalize(&out).map_err(|e| werr(&out, e))?;
        }
        Layout::plain(&out)
    }

    fn plain(out: &Path) -> Result<Layout, RunError> {
        let (Some(parent), Some(name)) = (out.parent(), out.file_name()) else {
            return Err(werr(
                out,
                "the dataset path must name a folder (not '/' or '..')",
            ));
        };
        let versions_name = format!(".{}.versions", name.to_string_lossy());
        Ok(Layout {
            out: out.to_path_buf(),
            parent: parent.to_path_buf(),
            versions: parent.join(&versions_name),
            versions_name,
        })
    }

    /// The version `out` links to (`v000007`), when it is one of ours.
    pub fn published_version(&self) -> Option<String> {
        let target = std::fs::read_link(&self.out).ok()?;
        let mut parts = target.components();
        let dir = parts.next()?.as_os_str().to_string_lossy().into_owned();
        let v = parts.next()?.as_os_str().to_string_lossy().into_owned();
        (parts.next().is_none() && dir == self.versions_name && version_number(&v).is_some())
            .then_some(v)
    }

    /// The published versions' numbers and names, oldest first.
    pub fn versions(&self) -> Result<Vec<(u32, String)>, RunError> {
        let rd = match std::fs::read_dir(&self.versions) {
            Ok(rd) => rd,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(werr(&self.versions, e)),
        };
        let mut out: Vec<(u32, String)> = rd
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                version_number(&name).map(|n| (n, name))
            })
            .collect();
        out.sort();
        Ok(out)
    }

    fn lock(&self) -> Result<DirLock, RunError> {
        std::fs::create_dir_all(&self.versions).map_err(|e| werr(&self.versions, e))?;
        lock_dir(&self.versions).map_err(|e| locked(&self.out, e))
    }
}

fn locked(out: &Path, e: std::io::Error) -> RunError {
    if e.kind() == std::io::ErrorKind::WouldBlock {
        RunError::Locked(out.to_path_buf())
    } else {
        werr(out, e)
    }
}

/// `v000007` → 7.
fn version_number(name: &str) -> Option<u32> {
    let digits = name.strip_prefix('v')?;
    (digits.len() == 6 && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

fn version_name(n: u32) -> String {
    format!("v{n:06}")
}

/// The folder that `out` resolves to now: the published version a reader
/// should read every file from (or `out` itself for a plain folder).
pub fn pin(out: &Path) -> std::io::Result<PathBuf> {
    std::fs::canonicalize(out)
}

/// How a run's staging folder starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Seed {
    /// Continue a staging folder a killed run left; else start from hard links to the current version.
    Resume,
    /// Start empty (a run that regenerates every case).
    Empty,
}

/// A run's folder under construction, with the dataset's lock held.
#[derive(Debug)]
pub(crate) struct Staging {
    /// Where the run writes (`.NAME.versions/staging`).
    pub dir: PathBuf,
    /// The version it will be published as.
    pub version: String,
    layout: Layout,
    fsync: bool,
    _lock: DirLock,
    _legacy_lock: Option<DirLock>,
}

/// Take the dataset's lock and prepare the staging folder of a new version
/// of `out` (with `cases/` in it). A plain folder left at `out` by an older
/// bonefrac becomes the first version; an empty one is removed.
pub(crate) fn stage(out: &Path, seed: Seed, fsync: bool) -> Result<Staging, RunError> {
    let layout = Layout::of(out)?;
    let lock = layout.lock()?;
    let legacy_lock = migrate_plain_folder(&layout)?;
    let staging = layout.versions.join(STAGING);
    let resumable = seed == Seed::Resume && staging.is_dir();
    if !resumable {
        remove_path(&staging)?;
        std::fs::create_dir(&staging).map_err(|e| werr(&staging, e))?;
        if seed == Seed::Resume
            && let Some(v) = layout.published_version()
        {
            link_tree(&layout.versions.join(v), &staging, true)?;
        }
    }
    std::fs::create_dir_all(staging.join("cases")).map_err(|e| werr(&staging, e))?;
    let next = layout.versions()?.last().map(|v| v.0).unwrap_or(0) + 1;
    Ok(Staging {
        dir: staging,
        version: version_name(next),
        layout,
        fsync,
        _lock: lock,
        _legacy_lock: legacy_lock,
    })
}

impl Staging {
    /// Publish the staging folder: renamed to its version, then `out`
    /// replaced by a link to it in one rename. Returns the version's folder.
    pub fn publish(self) -> Result<PathBuf, RunError> {
        let l = &self.layout;
        if self.fsync {
            sync_tree_dirs(&self.dir)?;
        }
        let fin = l.versions.join(&self.version);
        std::fs::rename(&self.dir, &fin).map_err(|e| werr(&fin, e))?;
        if self.fsync {
            sync_dir(&l.versions).map_err(|e| werr(&l.versions, e))?;
        }
        let name = l.out.file_name().unwrap_or_default().to_string_lossy();
        let tmp = l
            .parent
            .join(format!(".{name}.link-tmp-{}", std::process::id()));
        remove_path(&tmp)?;
        let target = Path::new(&l.versions_name).join(&self.version);
        symlink(&target, &tmp).map_err(|e| werr(&tmp, e))?;
        if let Err(e) = std::fs::rename(&tmp, &l.out) {
            let _ = std::fs::remove_file(&tmp);
            return Err(werr(&l.out, e));
        }
        if self.fsync {
            sync_dir(&l.parent).map_err(|e| werr(&l.parent, e))?;
        }
        Ok(fin)
    }
}

#[cfg(unix)]
fn symlink(target: &Path, link: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(target, link)
}

#[cfg(not(unix))]
fn symlink(_target: &Path, _link: &Path) -> std::io::Result<()> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "publishing a dataset version needs symbolic links (Unix)",
    ))
}

/// Remove a file, a link or a folder tree at `p`; absent is fine.
fn remove_path(p: &Path) -> Result<(), RunError> {
    let r = match std::fs::symlink_metadata(p) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => Err(e),
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p),
        Ok(_) => std::fs::remove_file(p),
    };
    r.map_err(|e| werr(p, e))
}

/// A plain folder at `out` (an older bonefrac's dataset, or a folder made
/// for the job): locked (an older bonefrac may be writing it), then renamed
/// into the versions folder as the next version and published; one that
/// holds nothing but a lock file and an empty `cases/` is removed.
fn migrate_plain_folder(l: &Layout) -> Result<Option<DirLock>, RunError> {
    let Ok(meta) = std::fs::symlink_metadata(&l.out) else {
        return Ok(None);
    };
    if meta.file_type().is_symlink() {
        return Ok(None);
    }
    if !meta.is_dir() {
        return Err(werr(&l.out, "exists and is not a folder"));
    }
    let legacy = lock_dir(&l.out).map_err(|e| locked(&l.out, e))?;
    let entries: Vec<String> = std::fs::read_dir(&l.out)
        .map_err(|e| werr(&l.out, e))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    let empty_cases = || {
        std::fs::read_dir(l.out.join("cases"))
            .map(|mut rd| rd.next().is_none())
            .unwrap_or(true)
    };
    if entries.iter().all(|n| n == ".lock" || n == "cases") && empty_cases() {
        let _ = std::fs::remove_dir(l.out.join("cases"));
        let _ = std::fs::remove_file(l.out.join(".lock"));
        std::fs::remove_dir(&l.out).map_err(|e| werr(&l.out, e))?;
        return Ok(Some(legacy));
    }
    if !entries
        .iter()
        .any(|n| n == "dataset.json" || n == "journal.jsonl")
    {
        return Err(werr(
            &l.out,
            "is a folder that holds no bonefrac dataset (no dataset.json or journal.jsonl): choose another --out, or empty it",
        ));
    }
    let n = l.versions()?.last().map(|v| v.0).unwrap_or(0) + 1;
    let fin = l.versions.join(version_name(n));
    std::fs::rename(&l.out, &fin).map_err(|e| werr(&fin, e))?;
    let tmp = l.parent.join(format!(
        "{}.link-tmp-{}",
        l.versions_name,
        std::process::id()
    ));
    remove_path(&tmp)?;
    symlink(&Path::new(&l.versions_name).join(version_name(n)), &tmp).map_err(|e| werr(&tmp, e))?;
    std::fs::rename(&tmp, &l.out).map_err(|e| werr(&l.out, e))?;
    Ok(Some(legacy))
}

/// Top-level entries of a version that a new version does not inherit: the
/// run report and `bonefrac stats` output describe the version they were made
/// for; the journal is copied (a run appends to it).
const NOT_LINKED: [&str; 2] = ["run.json", "stats"];

/// Fill `dst` with hard links to the files of `src` (copies where a link
/// fails), skipping hidden names (locks, temporaries) and, at the top,
/// [`NOT_LINKED`]; `journal.jsonl` is copied.
fn link_tree(src: &Path, dst: &Path, top: bool) -> Result<(), RunError> {
    for e in std::fs::read_dir(src).map_err(|e| werr(src, e))? {
        let e = e.map_err(|e| werr(src, e))?;
        let name = e.file_name();
        let n = name.to_string_lossy();
        if n.starts_with('.') || top && NOT_LINKED.contains(&n.as_ref()) {
            continue;
        }
        let (from, to) = (e.path(), dst.join(&name));
        let ft = e.file_type().map_err(|e| werr(&from, e))?;
        if ft.is_dir() {
            std::fs::create_dir(&to).map_err(|e| werr(&to, e))?;
            link_tree(&from, &to, false)?;
        } else if top && n == "journal.jsonl" {
            std::fs::copy(&from, &to).map_err(|e| werr(&to, e))?;
        } else if std::fs::hard_link(&from, &to).is_err() {
            std::fs::copy(&from, &to).map_err(|e| werr(&to, e))?;
        }
    }
    Ok(())
}

/// Flush the entries of `dir` and of its sub-folders (the files were flushed as they were written).
fn sync_tree_dirs(dir: &Path) -> Result<(), RunError> {
    for e in std::fs::read_dir(dir).map_err(|e| werr(dir, e))?.flatten() {
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            sync_tree_dirs(&e.path())?;
        }
    }
    sync_dir(dir).map_err(|e| werr(dir, e))
}

/// One version of a dataset, as [`prune`] found it.
#[derive(Clone, Debug, Serialize)]
pub struct VersionState {
    /// `v000007`.
    pub version: String,
    /// Its folder.
    pub path: PathBuf,
    /// Whether the dataset path links to it.
    pub current: bool,
    /// Whether it was (or, with `dry_run`, would be) removed.
    pub removed: bool,
}

/// Remove old versions of the dataset at `out`, keeping the current one and
/// the `keep − 1` newest others (`keep` ≥ 1). A version is renamed to a
/// hidden name before its files are deleted, so a reader that pinned it sees
/// it whole or not at all; files it shares with kept versions (hard links)
/// stay. A killed run's staging folder is left for it to resume. With
/// `dry_run` nothing is removed. Returns every version, oldest first.
pub fn prune(out: &Path, keep: u32, dry_run: bool) -> Result<Vec<VersionState>, RunError> {
    if keep == 0 {
        return Err(werr(out, "--keep must be at least 1 (the current version)"));
    }
    let l = Layout::of(out)?;
    if !l.versions.is_dir() {
        return Err(werr(
            out,
            format!(
                "no versions to prune ({} does not exist: not a dataset published by this bonefrac)",
                l.versions.display()
            ),
        ));
    }
    let _lock = l.lock()?;
    let current = l.published_version();
    let all = l.versions()?;
    let mut kept = 0;
    let mut states = Vec::new();
    for (_, v) in all.iter().rev() {
        let is_current = current.as_deref() == Some(v.as_str());
        let keep_it = if is_current {
            true
        } else if kept + u32::from(current.is_some()) < keep {
            kept += 1;
            true
        } else {
            false
        };
        states.push(VersionState {
            version: v.clone(),
            path: l.versions.join(v),
            current: is_current,
            removed: !keep_it,
        });
    }
    states.reverse();
    if !dry_run {
        for s in states.iter().filter(|s| s.removed) {
            let doomed = l
                .versions
                .join(format!(".{}.removing-{}", s.version, std::process::id()));
            std::fs::rename(&s.path, &doomed).map_err(|e| werr(&s.path, e))?;
            std::fs::remove_dir_all(&doomed).map_err(|e| werr(&doomed, e))?;
        }
        // Folders a killed prune was removing.
        for e in std::fs::read_dir(&l.versions)
            .map_err(|e| werr(&l.versions, e))?
            .flatten()
        {
            if e.file_name().to_string_lossy().contains(".removing-") {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    Ok(states)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_names_round_trip() {
        assert_eq!(version_number(&version_name(7)), Some(7));
        assert_eq!(version_number("v12"), None);
        assert_eq!(version_number("staging"), None);
        assert_eq!(version_number("v00000x"), None);
    }
}
