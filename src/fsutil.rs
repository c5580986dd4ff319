//! Small file-system helpers: atomic writes.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name a file is written under before it is renamed into place.
pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Write `bytes` to `path` through a temporary file in the same folder,
/// flushed to disk and then renamed, so `path` is either absent, the old
/// content, or the complete new content.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_sync(path, bytes, true)
}

/// [`write_atomic`], flushing the file to the disk before the rename only
/// with `fsync`. Without it the file is still never seen half-written (a
/// kill cannot tear a rename), but a power loss may lose it.
pub(crate) fn write_atomic_sync(path: &Path, bytes: &[u8], fsync: bool) -> std::io::Result<()> {
    let tmp = temp_path(path);
    let res = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        if fsync {
            f.sync_all()?;
        }
        std::fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Write `bytes` to `path` atomically ([`write_atomic_sync`]) unless the file
/// already holds exactly these bytes (so a resumed run leaves current files,
/// and their times, alone). Returns whether the file was written.
pub(crate) fn write_if_changed(path: &Path, bytes: &[u8], fsync: bool) -> std::io::Result<bool> {
    if let Ok(meta) = std::fs::metadata(path)
        && meta.len() == bytes.len() as u64
        && std::fs::read(path).map(|old| old == bytes).unwrap_or(false)
    {
        return Ok(false);
    }
    write_atomic_sync(path, bytes, fsync)?;
    Ok(true)
}

/// Flush a folder's entries (new names, renames) to disk. A no-op where
/// folders cannot be opened (not Unix).
pub(crate) fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::fs::File::open(dir)?.sync_all()?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// An exclusive lock on a dataset folder, held until dropped (or until the
/// process dies: the operating system releases it, so `kill -9` never leaves
/// a stale lock).
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
    /// The lock file.
    pub path: PathBuf,
}

/// Take the lock `DIR/.lock`, or fail with `WouldBlock` when another run holds it.
pub fn lock_dir(dir: &Path) -> std::io::Result<DirLock> {
    let path = dir.join(".lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)?;
    match file.try_lock() {
        Ok(()) => Ok(DirLock { _file: file, path }),
        Err(std::fs::TryLockError::WouldBlock) => Err(std::io::Error::new(
            std::io::ErrorKind::WouldBlock,
            format!("{} is locked by another bonefrac run", path.display()),
        )),
        Err(std::fs::TryLockError::Error(e)) => Err(e),
    }
}
