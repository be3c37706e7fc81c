//! The web client's files: its page, script and style, and under `pkg/` the WASM module
//! and its JavaScript bindings, from the table the build embedded (release binaries made by
//! `cargo xtask dist`), else from a folder on disk (`hempster serve --web DIR`).
//!
//! Every file is served from one shared copy ([`Bytes`], reference-counted): a hundred
//! clients fetching the 7 MB module hold one module between them, not a hundred. Files on
//! disk are read off the runtime's workers and kept until they change.

use axum::extract::State;
use axum::http::{HeaderMap, Method, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

include!(concat!(env!("OUT_DIR"), "/web_assets.rs"));

/// Where the web client's files come from.
#[derive(Clone, Debug, Default)]
pub struct WebFiles {
    /// Files compiled into the binary: (path, bytes).
    pub embedded: &'static [(&'static str, &'static [u8])],
    /// A folder to read files from when they are not embedded.
    pub dir: Option<PathBuf>,
    /// Files read from the folder, by path: the version they were read at, and the bytes.
    read: Arc<Mutex<HashMap<String, (u64, Bytes)>>>,
}

impl WebFiles {
    /// What this binary embedded, and `dir` for anything else.
    pub fn new(dir: Option<PathBuf>) -> Self {
        WebFiles::with(EMBEDDED, dir)
    }

    /// Files from `embedded`, then `dir`.
    pub fn with(embedded: &'static [(&'static str, &'static [u8])], dir: Option<PathBuf>) -> Self {
        WebFiles {
            embedded,
            dir,
            read: Arc::default(),
        }
    }

    /// One line for the server's start-up banner.
    pub fn describe(&self) -> String {
        if !self.embedded.is_empty() {
            let bytes: usize = self.embedded.iter().map(|(_, b)| b.len()).sum();
            format!(
                "web client embedded ({} files, {} KiB)",
                self.embedded.len(),
                bytes / 1024
            )
        } else {
            match &self.dir {
                Some(d) if d.is_dir() => format!("web client from {}", d.display()),
                Some(d) => format!(
                    "no web client: {} is missing (`cargo xtask run` builds it)",
                    d.display()
                ),
                None => "no web client".into(),
            }
        }
    }

    /// Every file's path: the embedded ones, else the folder's (two levels: `pkg/`).
    pub fn paths(&self) -> Vec<String> {
        if !self.embedded.is_empty() {
            return self.embedded.iter().map(|(p, _)| p.to_string()).collect();
        }
        let Some(dir) = &self.dir else {
            return Vec::new();
        };
        let mut out = Vec::new();
        let mut folders = vec![(dir.clone(), String::new(), 0)];
        while let Some((folder, prefix, depth)) = folders.pop() {
            for entry in std::fs::read_dir(&folder).into_iter().flatten().flatten() {
                let name = entry.file_name().to_string_lossy().to_string();
                let path = entry.path();
                if path.is_dir() && depth < 1 {
                    folders.push((path, format!("{prefix}{name}/"), depth + 1));
                } else if path.is_file() {
                    out.push(format!("{prefix}{name}"));
                }
            }
        }
        out.sort();
        out
    }

    /// Which version of the file at `path` [`WebFiles::get`] gives: 0 for an embedded file
    /// (it never changes), else its modification time and length on disk, so a rebuilt
    /// file is told from the one before without reading it.
    pub fn version(&self, path: &str) -> u64 {
        if self.embedded.iter().any(|(p, _)| *p == path) {
            return 0;
        }
        let Some(file) = self.on_disk(path) else {
            return 0;
        };
        std::fs::metadata(file).map_or(0, |m| version_of(&m))
    }

    /// Where `path` is on disk, when it is a path inside the folder: paths that climb out of
    /// it (`..`, absolute, backslashes) are never read.
    fn on_disk(&self, path: &str) -> Option<PathBuf> {
        let safe = !path.is_empty()
            && !path.contains('\\')
            && path
                .split('/')
                .all(|part| !part.is_empty() && part != "." && part != "..");
        if !safe {
            return None;
        }
        Some(self.dir.as_ref()?.join(path))
    }

    /// The file at `path` (relative, `/`-separated) and its version, if there is one; a
    /// file on disk is read (off the runtime's workers) only when it changed since.
    pub async fn get(&self, path: &str) -> Option<(u64, Bytes)> {
        if let Some((_, bytes)) = self.embedded.iter().find(|(p, _)| *p == path) {
            return Some((0, Bytes::from_static(bytes)));
        }
        let file = self.on_disk(path)?;
        let meta = tokio::fs::metadata(&file).await.ok()?;
        if !meta.is_file() {
            return None;
        }
        let version = version_of(&meta);
        if let Some((v, bytes)) = self.read.lock().expect("the web files").get(path)
            && *v == version
        {
            return Some((version, bytes.clone()));
        }
        let bytes = Bytes::from(tokio::fs::read(&file).await.ok()?);
        self.read
            .lock()
            .expect("the web files")
            .insert(path.to_string(), (version, bytes.clone()));
        Some((version, bytes))
    }

    /// [`WebFiles::get`] for a thread of its own (the gzip warm-up), reading as it goes.
    pub fn get_blocking(&self, path: &str) -> Option<Bytes> {
        if let Some((_, bytes)) = self.embedded.iter().find(|(p, _)| *p == path) {
            return Some(Bytes::from_static(bytes));
        }
        std::fs::read(self.on_disk(path)?).ok().map(Bytes::from)
    }
}

/// A file's version from its metadata: modification time and length.
fn version_of(meta: &std::fs::Metadata) -> u64 {
    let modified = meta
        .modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos() as u64);
    modified ^ meta.len().rotate_left(40)
}

/// The content type browsers need, by extension (WASM streaming compilation insists on
/// `application/wasm`).
pub fn content_type(path: &str) -> &'static str {
    match path.rsplit('.').next() {
        Some("wasm") => "application/wasm",
        Some("js" | "mjs") => "text/javascript; charset=utf-8",
        Some("html") => "text/html; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("json") => "application/json",
        Some("png") => "image/png",
        Some("glb") => "model/gltf-binary",
        _ => "application/octet-stream",
    }
}

/// A cached file's gzipped copy, and the version of the file it was made from.
type Gzipped = (u64, Bytes);

/// Gzipped copies of files, made once for each version and kept: [`GzipCache::warm`]
/// makes them all when the server starts (the 7 MB WASM module takes most of a second at
/// the best compression), a file first asked for or changed on disk (`cargo xtask web`
/// while serving: a new [`WebFiles::version`]) is compressed for that request, off the
/// runtime's workers.
#[derive(Clone, Debug, Default)]
pub struct GzipCache(Arc<Mutex<HashMap<String, Gzipped>>>);

impl GzipCache {
    /// The cached copy under `key` when it was made from `version`.
    fn cached(&self, key: &str, version: u64) -> Option<Bytes> {
        match self.0.lock().expect("the gzip cache").get(key) {
            Some((v, z)) if *v == version => Some(z.clone()),
            _ => None,
        }
    }

    /// `bytes` gzipped, from the cache under `key` when made from the same `version` of
    /// them (0 for bytes that never change while the server runs); compresses here.
    pub fn get(&self, key: &str, version: u64, bytes: &[u8]) -> Bytes {
        if let Some(z) = self.cached(key, version) {
            return z;
        }
        let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        let z = std::io::Write::write_all(&mut encoder, bytes)
            .and_then(|()| encoder.finish())
            .map(Bytes::from)
            .unwrap_or_default();
        self.0
            .lock()
            .expect("the gzip cache")
            .insert(key.to_string(), (version, z.clone()));
        z
    }

    /// [`GzipCache::get`] for a request: a copy not yet made is compressed on the blocking
    /// pool, never on the runtime's workers.
    pub async fn get_async(&self, key: &str, version: u64, bytes: Bytes) -> Bytes {
        if let Some(z) = self.cached(key, version) {
            return z;
        }
        let cache = self.clone();
        let key = key.to_string();
        tokio::task::spawn_blocking(move || cache.get(&key, version, &bytes))
            .await
            .unwrap_or_default()
    }

    /// Compresses every web file and track ahead of the first request, on a thread of its
    /// own (a request meanwhile compresses what it needs itself).
    pub fn warm(&self, web: &WebFiles, tracks: Vec<(String, Bytes)>) {
        let cache = self.clone();
        let web = web.clone();
        std::thread::spawn(move || {
            for path in web.paths() {
                if let Some(bytes) = web.get_blocking(&path) {
                    cache.get(&path, web.version(&path), &bytes);
                }
            }
            for (key, bytes) in tracks {
                cache.get(&key, 0, &bytes);
            }
        });
    }
}

/// A file's response: gzipped when the client takes gzip and the type compresses well
/// (not for images), else as it is; the body shares the bytes, it copies nothing.
pub async fn file_response(
    cache: &GzipCache,
    headers: &HeaderMap,
    key: &str,
    version: u64,
    content_type: &'static str,
    bytes: Bytes,
) -> Response {
    let takes_gzip = headers
        .get(header::ACCEPT_ENCODING)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|e| e.trim().starts_with("gzip")));
    let compresses = !content_type.starts_with("image/") && bytes.len() > 512;
    if takes_gzip && compresses {
        let z = cache.get_async(key, version, bytes.clone()).await;
        if !z.is_empty() {
            return (
                [
                    (header::CONTENT_TYPE, content_type),
                    (header::CONTENT_ENCODING, "gzip"),
                    (header::VARY, "accept-encoding"),
                ],
                z,
            )
                .into_response();
        }
    }
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::VARY, "accept-encoding"),
        ],
        bytes,
    )
        .into_response()
}

/// Any path no route took: a web client file (GET and HEAD only), or 404.
pub async fn serve(
    State(state): State<crate::AppState>,
    method: Method,
    uri: Uri,
    headers: HeaderMap,
) -> Response {
    if method != Method::GET && method != Method::HEAD {
        return (
            StatusCode::METHOD_NOT_ALLOWED,
            [(header::ALLOW, "GET, HEAD")],
            "the web files are read with GET or HEAD",
        )
            .into_response();
    }
    let path = uri.path().trim_start_matches('/');
    match state.web.get(path).await {
        Some((version, bytes)) => {
            file_response(
                &state.gzip,
                &headers,
                path,
                version,
                content_type(path),
                bytes,
            )
            .await
        }
        None => (StatusCode::NOT_FOUND, "no such file").into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    static TABLE: &[(&str, &[u8])] = &[("web_client.js", b"export {}"), ("a/b.wasm", b"\0asm")];

    #[test]
    fn embedded_files_come_first_and_paths_cannot_climb_out() {
        let dir = std::env::temp_dir().join(format!("hempster-web-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("extra.js"), "// on disk").unwrap();
        std::fs::write(dir.join("web_client.js"), "// shadowed").unwrap();
        let web = WebFiles::with(TABLE, Some(dir.clone()));
        assert_eq!(
            web.get_blocking("web_client.js").as_deref(),
            Some(&b"export {}"[..])
        );
        assert_eq!(web.get_blocking("a/b.wasm").as_deref(), Some(&b"\0asm"[..]));
        assert_eq!(
            web.get_blocking("extra.js").as_deref(),
            Some(&b"// on disk"[..])
        );
        for evil in [
            "../Cargo.toml",
            "a/../../x",
            "/etc/passwd",
            "a\\..\\b",
            "",
            "a//b",
        ] {
            assert!(web.get_blocking(evil).is_none(), "{evil}");
        }
        assert_eq!(content_type("x/web_client_bg.wasm"), "application/wasm");
        assert!(web.describe().starts_with("web client embedded (2 files"));
        // Gzip round trip, made once.
        let cache = GzipCache::default();
        let text = "hempster ".repeat(200);
        let z = cache.get("t", 0, text.as_bytes());
        assert!(z.len() < text.len() / 10);
        let mut back = String::new();
        std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(&z[..]), &mut back)
            .unwrap();
        assert_eq!(back, text);
        // The same copy again: the same allocation.
        assert_eq!(z.as_ptr(), cache.get("t", 0, text.as_bytes()).as_ptr());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_file_changed_on_disk_is_not_served_from_a_stale_gzip() {
        let dir = std::env::temp_dir().join(format!("hempster-stale-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("pkg")).unwrap();
        let web = WebFiles::with(&[], Some(dir.clone()));
        let path = "pkg/web_client.js";
        let cache = GzipCache::default();
        let old = "old build ".repeat(100);
        let new = "new build ".repeat(100);
        std::fs::write(dir.join(path), &old).unwrap();
        cache.get(path, web.version(path), &web.get_blocking(path).unwrap());
        // Rebuilt a second later, the same length.
        std::fs::write(dir.join(path), &new).unwrap();
        let later = std::time::SystemTime::now() + std::time::Duration::from_secs(1);
        std::fs::File::options()
            .write(true)
            .open(dir.join(path))
            .unwrap()
            .set_modified(later)
            .unwrap();
        let z = cache.get(path, web.version(path), &web.get_blocking(path).unwrap());
        let mut back = String::new();
        std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(&z[..]), &mut back)
            .unwrap();
        assert_eq!(back, new);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_web_folder_lists_its_files_and_its_packages() {
        let dir = std::env::temp_dir().join(format!("hempster-paths-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("pkg")).unwrap();
        std::fs::write(dir.join("index.html"), "<!doctype html>").unwrap();
        std::fs::write(dir.join("pkg/web_client.js"), "export {}").unwrap();
        let web = WebFiles::with(&[], Some(dir.clone()));
        assert_eq!(web.paths(), ["index.html", "pkg/web_client.js"]);
        let embedded = WebFiles::with(TABLE, Some(dir.clone()));
        assert_eq!(embedded.paths(), ["web_client.js", "a/b.wasm"]);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
