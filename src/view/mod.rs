//! The dataset viewer's data (`bonefrac view`): what the browser page asks
//! for, answered from a dataset folder. No HTTP here: the binary's server
//! (`cli/view.rs`) and `--static` both call [`respond`].
//!
//! Routes (relative, so a `--static` folder works behind any file server):
//!
//! | path | answer |
//! |---|---|
//! | `/`, `/index.html` | the page (`viewer/index.html`) |
//! | `/assets/…` | the page's script and style, three.js (vendored, pinned, MIT) |
//! | `/api/cases.json` | every row of `cases.parquet` (and `dataset.json`) |
//! | `/data/<rel>` | a file of the dataset (`case.json`, `pattern.svg`, …) |
//! | `/glb/<rel>` | a fragment mesh file of the dataset as GLB (the export's GLB writer; a `.glb` file as is) |
//!
//! Every dataset path is decoded (`%2e%2e` is `..`), refused if a component
//! is `..`, and resolved with symlinks followed: the answer must lie inside
//! the dataset root as resolved now (the root itself may be a symlink, e.g.
//! a published snapshot swapped atomically), or the request is refused.

mod json;

use crate::mesh::io::read_mesh;
use std::path::{Component, Path, PathBuf};

pub use json::parquet_json;

/// The page and its assets, compiled into the binary so the viewer works offline.
pub const ASSETS: &[(&str, &[u8])] = &[
    ("index.html", include_bytes!("../../viewer/index.html")),
    ("assets/app.js", include_bytes!("../../viewer/app.js")),
    ("assets/style.css", include_bytes!("../../viewer/style.css")),
    (
        "assets/three/build/three.module.js",
        include_bytes!("../../viewer/vendor/three/build/three.module.js"),
    ),
    (
        "assets/three/build/three.core.js",
        include_bytes!("../../viewer/vendor/three/build/three.core.js"),
    ),
    (
        "assets/three/examples/jsm/loaders/GLTFLoader.js",
        include_bytes!("../../viewer/vendor/three/examples/jsm/loaders/GLTFLoader.js"),
    ),
    (
        "assets/three/examples/jsm/utils/BufferGeometryUtils.js",
        include_bytes!("../../viewer/vendor/three/examples/jsm/utils/BufferGeometryUtils.js"),
    ),
    (
        "assets/three/examples/jsm/utils/SkeletonUtils.js",
        include_bytes!("../../viewer/vendor/three/examples/jsm/utils/SkeletonUtils.js"),
    ),
    (
        "assets/three/examples/jsm/controls/OrbitControls.js",
        include_bytes!("../../viewer/vendor/three/examples/jsm/controls/OrbitControls.js"),
    ),
    (
        "assets/three/LICENSE",
        include_bytes!("../../viewer/vendor/three/LICENSE"),
    ),
];

/// A request the viewer could not answer, with the HTTP status it maps to.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// No such route or file (404).
    #[error("not found: {0}")]
    NotFound(String),
    /// The path leaves the dataset root, by `..` or a symlink (403).
    #[error("refused: {0} is outside the dataset")]
    Outside(String),
    /// The path is not valid percent-encoded UTF-8 (400).
    #[error("bad path: {0}")]
    BadPath(String),
    /// The dataset's files could not be read or converted (500).
    #[error("{path}: {message}")]
    Dataset {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl ViewError {
    /// The HTTP status code.
    pub fn status(&self) -> u16 {
        match self {
            ViewError::NotFound(_) => 404,
            ViewError::Outside(_) => 403,
            ViewError::BadPath(_) => 400,
            ViewError::Dataset { .. } => 500,
        }
    }
}

/// An answer: its content type and bytes.
#[derive(Debug)]
pub struct Reply {
    /// MIME type.
    pub content_type: &'static str,
    /// The body.
    pub body: Vec<u8>,
}

/// The MIME type of a file name.
pub fn content_type(name: &str) -> &'static str {
    let ext = name.rsplit('.').next().unwrap_or("");
    match ext {
        "html" => "text/html; charset=utf-8",
        "js" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "json" | "jsonl" => "application/json",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "glb" => "model/gltf-binary",
        "txt" | "toml" | "csv" => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// Percent-decode a URL path (without its query), as UTF-8.
pub fn percent_decode(s: &str) -> Result<String, ViewError> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| ViewError::BadPath(s.into()))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| ViewError::BadPath(s.into()))
}

/// The file `rel` (decoded, `/`-separated, relative to the dataset root
/// `root`) resolved with symlinks followed, if it lies inside the root as
/// resolved now. `..` components, absolute paths and NUL are refused before
/// touching the disk; a symlink out of the root is refused after resolving.
pub fn dataset_file(root: &Path, rel: &str) -> Result<PathBuf, ViewError> {
    if rel.contains('\0') || rel.contains('\\') {
        return Err(ViewError::BadPath(rel.into()));
    }
    let rp = Path::new(rel);
    for c in rp.components() {
        match c {
            Component::Normal(_) | Component::CurDir => {}
            _ => return Err(ViewError::Outside(rel.into())),
        }
    }
    let real_root = root.canonicalize().map_err(|e| ViewError::Dataset {
        path: root.to_path_buf(),
        message: format!("the dataset folder cannot be resolved: {e}"),
    })?;
    let joined = real_root.join(rp);
    let real = match joined.canonicalize() {
        Ok(p) => p,
        Err(_) => return Err(ViewError::NotFound(rel.into())),
    };
    if !real.starts_with(&real_root) {
        return Err(ViewError::Outside(rel.into()));
    }
    if !real.is_file() {
        return Err(ViewError::NotFound(rel.into()));
    }
    Ok(real)
}

/// Answer a GET for `url` (path and optional query, percent-encoded) on the
/// dataset at `root`.
pub fn respond(root: &Path, url: &str) -> Result<Reply, ViewError> {
    let path = url.split(['?', '#']).next().unwrap_or("");
    let path = percent_decode(path)?;
    let path = path.trim_start_matches('/');
    let path = if path.is_empty() { "index.html" } else { path };
    if let Some((name, bytes)) = ASSETS.iter().find(|(n, _)| *n == path) {
        return Ok(Reply {
            content_type: content_type(name),
            body: bytes.to_vec(),
        });
    }
    if path == "api/cases.json" {
        return cases_json(root).map(|body| Reply {
            content_type: "application/json",
            body,
        });
    }
    if let Some(rel) = path.strip_prefix("data/") {
        let file = dataset_file(root, rel)?;
        let body = std::fs::read(&file).map_err(|e| ViewError::Dataset {
            path: file.clone(),
            message: e.to_string(),
        })?;
        return Ok(Reply {
            content_type: content_type(rel),
            body,
        });
    }
    if let Some(rel) = path.strip_prefix("glb/") {
        let file = dataset_file(root, rel)?;
        return glb_of(&file).map(|body| Reply {
            content_type: "model/gltf-binary",
            body,
        });
    }
    Err(ViewError::NotFound(path.into()))
}

/// A mesh file as GLB: a `.glb` as is, a PLY / OBJ / STL through the export's
/// GLB writer (one primitive per face label; PLY keeps the labels).
pub fn glb_of(file: &Path) -> Result<Vec<u8>, ViewError> {
    let err = |message: String| ViewError::Dataset {
        path: file.to_path_buf(),
        message,
    };
    if file.extension().is_some_and(|e| e == "glb") {
        return std::fs::read(file).map_err(|e| err(e.to_string()));
    }
    let mesh = read_mesh(file).map_err(|e| err(e.to_string()))?;
    let name = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    crate::export::glb_bytes(&mesh, &name).map_err(|e| err(e.to_string()))
}

/// `{"dataset": dataset.json or null, "cases": [every row of cases.parquet]}`.
pub fn cases_json(root: &Path) -> Result<Vec<u8>, ViewError> {
    let cp = dataset_file(root, "cases.parquet")?;
    let rows = parquet_json(&cp).map_err(|message| ViewError::Dataset {
        path: cp.clone(),
        message,
    })?;
    let info = dataset_file(root, "dataset.json")
        .ok()
        .and_then(|p| std::fs::read(p).ok())
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .unwrap_or(serde_json::Value::Null);
    let doc = serde_json::json!({ "dataset": info, "cases": rows });
    serde_json::to_vec(&doc).map_err(|e| ViewError::Dataset {
        path: cp,
        message: e.to_string(),
    })
}

/// Write a self-contained copy of the viewer for the dataset at `root` into
/// `out` (`bonefrac view DIR --static OUT`): the page and its assets, the
/// case table, and for every ok case its `case.json`, `pattern.svg`, its
/// radiographs and their masks, and one
/// GLB per fragment, at the paths the page asks for. Serve `out` with any
/// static file server (browsers refuse ES modules from `file://`).
/// Returns the number of files written.
pub fn write_static(root: &Path, out: &Path) -> Result<usize, ViewError> {
    let werr = |p: &Path, e: std::io::Error| ViewError::Dataset {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    let write = |rel: &str, bytes: &[u8]| -> Result<(), ViewError> {
        let p = out.join(rel);
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).map_err(|e| werr(d, e))?;
        }
        crate::fsutil::write_atomic_sync(&p, bytes, false).map_err(|e| werr(&p, e))
    };
    let mut n = 0;
    for (name, bytes) in ASSETS {
        write(name, bytes)?;
        n += 1;
    }
    let cases = cases_json(root)?;
    write("api/cases.json", &cases)?;
    n += 1;
    let doc: serde_json::Value =
        serde_json::from_slice(&cases).map_err(|e| ViewError::Dataset {
            path: root.join("cases.parquet"),
            message: e.to_string(),
        })?;
    for row in doc["cases"].as_array().into_iter().flatten() {
        let (Some(status), Some(path)) = (row["status"].as_str(), row["path"].as_str()) else {
            continue;
        };
        if status != "ok" {
            continue;
        }
        let case_json = format!("{path}/case.json");
        let file = dataset_file(root, &case_json)?;
        let bytes = std::fs::read(&file).map_err(|e| werr(&file, e))?;
        write(&format!("data/{case_json}"), &bytes)?;
        n += 1;
        if let Ok(svg) = dataset_file(root, &format!("{path}/pattern.svg")) {
            let b = std::fs::read(&svg).map_err(|e| werr(&svg, e))?;
            write(&format!("data/{path}/pattern.svg"), &b)?;
            n += 1;
        }
        let rec: serde_json::Value =
            serde_json::from_slice(&bytes).map_err(|e| ViewError::Dataset {
                path: file.clone(),
                message: e.to_string(),
            })?;
        for f in rec["fragments"].as_array().into_iter().flatten() {
            if let Some(mesh) = view_mesh_file(f) {
                let src = dataset_file(root, &mesh)?;
                write(&format!("glb/{mesh}"), &glb_of(&src)?)?;
                n += 1;
            }
        }
        // The CT's slice previews, the radiographs and their masks (the
        // page draws them).
        for p in rec["volume"]["previews"].as_array().into_iter().flatten() {
            if let Some(rel) = p.as_str() {
                let src = dataset_file(root, rel)?;
                let b = std::fs::read(&src).map_err(|e| werr(&src, e))?;
                write(&format!("data/{rel}"), &b)?;
                n += 1;
            }
        }
        for r in rec["volume"]["radiographs"]
            .as_array()
            .into_iter()
            .flatten()
        {
            let masks = r["masks"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|m| &m["path"]);
            for p in [&r["path"], &r["fracture_mask"]].into_iter().chain(masks) {
                if let Some(rel) = p.as_str() {
                    let src = dataset_file(root, rel)?;
                    let b = std::fs::read(&src).map_err(|e| werr(&src, e))?;
                    write(&format!("data/{rel}"), &b)?;
                    n += 1;
                }
            }
        }
    }
    Ok(n)
}

/// The file of a `case.json` fragment the page shows: its GLB when written,
/// else its PLY (labels), else its first file. `app.js` chooses the same.
fn view_mesh_file(fragment: &serde_json::Value) -> Option<String> {
    let files: Vec<&str> = fragment["files"]
        .as_array()?
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    files
        .iter()
        .find(|f| f.ends_with(".glb"))
        .or_else(|| files.iter().find(|f| f.ends_with(".ply")))
        .or(files.first())
        .map(|s| s.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dataset() -> (tempfile::TempDir, PathBuf) {
        let t = tempfile::tempdir().unwrap();
        let root = t.path().join("v1");
        std::fs::create_dir_all(root.join("cases/case_000000")).unwrap();
        std::fs::write(root.join("cases/case_000000/case.json"), b"{}").unwrap();
        std::fs::write(t.path().join("secret.txt"), b"secret").unwrap();
        (t, root)
    }

    #[test]
    fn paths_outside_the_dataset_are_refused() {
        let (t, root) = dataset();
        assert!(dataset_file(&root, "cases/case_000000/case.json").is_ok());
        assert!(dataset_file(&root, "./cases/case_000000/case.json").is_ok());
        for bad in [
            "../secret.txt",
            "cases/../../secret.txt",
            "/etc/passwd",
            "a\0b",
        ] {
            assert!(
                matches!(
                    dataset_file(&root, bad),
                    Err(ViewError::Outside(_) | ViewError::BadPath(_))
                ),
                "{bad}"
            );
        }
        // Encoded dots decode to `..` before the check.
        let e = respond(&root, "/data/%2e%2e/secret.txt").unwrap_err();
        assert_eq!(e.status(), 403, "{e}");
        let e = respond(&root, "/data/cases%2F..%2F..%2Fsecret.txt").unwrap_err();
        assert_eq!(e.status(), 403, "{e}");
        assert_eq!(respond(&root, "/data/%zz").unwrap_err().status(), 400);
        assert_eq!(
            respond(&root, "/data/nothing.json").unwrap_err().status(),
            404
        );
        // A folder is not a file.
        assert_eq!(respond(&root, "/data/cases").unwrap_err().status(), 404);
        // A symlink out of the dataset is refused; one inside it is followed.
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(t.path().join("secret.txt"), root.join("leak.txt")).unwrap();
            assert_eq!(respond(&root, "/data/leak.txt").unwrap_err().status(), 403);
            std::os::unix::fs::symlink(root.join("cases"), root.join("alias")).unwrap();
            assert!(respond(&root, "/data/alias/case_000000/case.json").is_ok());
        }
    }

    /// The dataset folder may be a symlink to a version folder, swapped
    /// while the viewer runs: it is resolved on every request.
    #[cfg(unix)]
    #[test]
    fn a_dataset_symlink_is_followed_and_re_resolved() {
        let (t, v1) = dataset();
        let v2 = t.path().join("v2");
        std::fs::create_dir_all(&v2).unwrap();
        std::fs::write(v2.join("only_v2.txt"), b"2").unwrap();
        let link = t.path().join("current");
        std::os::unix::fs::symlink(&v1, &link).unwrap();
        assert!(respond(&link, "/data/cases/case_000000/case.json").is_ok());
        assert_eq!(
            respond(&link, "/data/only_v2.txt").unwrap_err().status(),
            404
        );
        let tmp = t.path().join("current.tmp");
        std::os::unix::fs::symlink(&v2, &tmp).unwrap();
        std::fs::rename(&tmp, &link).unwrap();
        assert_eq!(respond(&link, "/data/only_v2.txt").unwrap().body, b"2");
        // v1 is outside the dataset now.
        let e = respond(&link, "/data/../v1/cases/case_000000/case.json").unwrap_err();
        assert_eq!(e.status(), 403);
    }

    #[test]
    fn the_page_and_three_js_are_embedded() {
        let (_t, root) = dataset();
        let page = respond(&root, "/").unwrap();
        assert!(page.content_type.starts_with("text/html"));
        let html = String::from_utf8(page.body).unwrap();
        // Every asset the import map and the page name is served.
        for name in [
            "assets/app.js",
            "assets/style.css",
            "assets/three/build/three.module.js",
            "assets/three/build/three.core.js",
        ] {
            let r = respond(&root, &format!("/{name}?v=1")).unwrap();
            assert!(!r.body.is_empty(), "{name}");
        }
        assert!(html.contains("./assets/three/build/three.module.js"));
        let lic = respond(&root, "/assets/three/LICENSE").unwrap();
        assert!(String::from_utf8_lossy(&lic.body).contains("MIT License"));
    }
}
