//! The run journal `journal.jsonl`: one JSON line per completed case, appended
//! after the case folder has been renamed into place (and flushed to the disk
//! first with `output.fsync`).
//!
//! A line records the case's input hash and every file of the case with its
//! size and XXH3-128 hash (fast, for integrity, not security), so `--resume`
//! can tell a current, intact case from a stale or damaged one without
//! trusting modification times. A line cut short
//! by a crash does not parse and is dropped; the journal is rewritten
//! (compacted, sorted by case, atomically) at the start and at the end of
//! every run, so apart from the `_ms` fields it is byte-identical between runs.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;

/// A file of a case, as written.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct FileEntry {
    /// Path relative to the dataset root.
    pub path: String,
    /// Size in bytes.
    pub size: u64,
    /// XXH3-128 hash of the content (32 hex digits).
    pub xxh3: String,
}

/// One completed case.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JournalEntry {
    /// Case index.
    pub case_id: u32,
    /// Hash of everything the case depends on.
    pub input_hash: String,
    /// `ok` or `failed`.
    pub status: String,
    /// Rejected attempts.
    pub rejections: u32,
    /// Every file of the case folder, sorted by path.
    pub files: Vec<FileEntry>,
    /// Sampling, cutting and closing time, ms (differs between runs).
    pub generate_ms: f64,
    /// Encoding and writing time, ms (differs between runs).
    pub write_ms: f64,
}

impl JournalEntry {
    /// Whether every file is present with the recorded size and hash.
    pub fn verify(&self, root: &Path) -> bool {
        self.files.iter().all(|f| {
            let p = root.join(&f.path);
            match std::fs::metadata(&p) {
                Ok(m) if m.len() == f.size => std::fs::read(&p)
                    .map(|b| content_hash(&b) == f.xxh3)
                    .unwrap_or(false),
                _ => false,
            }
        })
    }
}

/// The file entry of `bytes` written at `path`.
pub(crate) fn file_entry(path: String, bytes: &[u8]) -> FileEntry {
    FileEntry {
        path,
        size: bytes.len() as u64,
        xxh3: content_hash(bytes),
    }
}

/// XXH3-128 of `bytes`, 32 lowercase hex digits.
pub(crate) fn content_hash(bytes: &[u8]) -> String {
    format!("{:032x}", xxhash_rust::xxh3::xxh3_128(bytes))
}

/// Read `journal.jsonl` (absent = empty): the last valid line of each case
/// wins. A last line without its newline that does not parse is a write cut
/// short (a kill or a full disk) and is skipped; any other line that does not
/// parse is an error naming its line (`InvalidData`), never silently dropped.
pub fn read_journal(path: &Path) -> std::io::Result<BTreeMap<u32, JournalEntry>> {
    let text = match std::fs::read(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(e),
    };
    parse_journal(&text)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))
}

/// A journal line that is neither an entry nor a write cut short.
#[derive(Debug, thiserror::Error)]
#[error("line {line}: not a journal entry: {message}")]
pub struct JournalLineError {
    /// 1-based line number.
    pub line: usize,
    /// What the JSON reader said.
    pub message: String,
}

/// Parse the text of `journal.jsonl` as [`read_journal`] does.
pub fn parse_journal(text: &[u8]) -> Result<BTreeMap<u32, JournalEntry>, JournalLineError> {
    let mut out = BTreeMap::new();
    let mut lines = text.split(|&b| b == b'\n').enumerate().peekable();
    while let Some((i, line)) = lines.next() {
        // The piece after the last newline: empty for a complete file.
        let last = lines.peek().is_none();
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        match serde_json::from_slice::<JournalEntry>(line) {
            Ok(e) => {
                let folder = format!("cases/case_{:06}/", e.case_id);
                if let Some(f) = e.files.iter().find(|f| {
                    f.path.strip_prefix(&folder).is_none_or(|name| {
                        name.is_empty() || name.contains(['/', '\\']) || name.starts_with('.')
                    })
                }) {
                    return Err(JournalLineError {
                        line: i + 1,
                        message: format!(
                            "file '{}' is not a file of case {}'s folder {folder}",
                            f.path, e.case_id
                        ),
                    });
                }
                out.insert(e.case_id, e);
            }
            Err(_) if last => {}
            Err(e) => {
                return Err(JournalLineError {
                    line: i + 1,
                    message: e.to_string(),
                });
            }
        }
    }
    Ok(out)
}

/// Rewrite `journal.jsonl` atomically with `entries`, one line each, in case order.
pub(crate) fn write_journal(
    path: &Path,
    entries: &BTreeMap<u32, JournalEntry>,
    fsync: bool,
) -> std::io::Result<()> {
    let mut text = Vec::new();
    for e in entries.values() {
        serde_json::to_writer(&mut text, e).map_err(std::io::Error::other)?;
        text.push(b'\n');
    }
    crate::fsutil::write_atomic_sync(path, &text, fsync)
}

/// An open journal that completed cases are appended to, from any thread.
#[derive(Debug)]
pub(crate) struct JournalWriter {
    file: Mutex<std::fs::File>,
    fsync: bool,
}

impl JournalWriter {
    /// Open `path` for appending (created when absent); with `fsync` every
    /// appended line is flushed to the disk before `append` returns.
    pub fn open(path: &Path, fsync: bool) -> std::io::Result<JournalWriter> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)?;
        Ok(JournalWriter {
            file: Mutex::new(file),
            fsync,
        })
    }

    /// Append one entry as a single write (one `write` call, so a kill never
    /// leaves half a line followed by another), flushed to the disk with `fsync`.
    pub fn append(&self, entry: &JournalEntry) -> std::io::Result<()> {
        let mut line = serde_json::to_vec(entry).map_err(std::io::Error::other)?;
        line.push(b'\n');
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        let before = f.metadata()?.len();
        let res = f.write_all(&line).and_then(|()| match self.fsync {
            true => f.sync_data(),
            false => Ok(()),
        });
        if res.is_err() {
            // A full disk wrote part of the line: take it back, so the
            // journal never holds half an entry under its own name.
            let _ = f.set_len(before);
        }
        res
    }
}
