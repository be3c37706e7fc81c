//! The web client's files: its page, script and style, and under `pkg/` the WASM module
//! and its JavaScript bindings, from the table the build embedded (release binaries made by
//! `cargo xtask dist`), else from a folder on disk (`hempster serve --web DIR`).

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use std::path::PathBuf;

include!(concat!(env!("OUT_DIR"), "/web_assets.rs"));

/// Where the web client's files come from.
#[derive(Clone, Debug, Default)]
pub struct WebFiles {
    /// Files compiled into the binary: (path, bytes).
    pub embedded: &'static [(&'static str, &'static [u8])],
    /// A folder to read files from when they are not embedded.
    pub dir: Option<PathBuf>,
}

impl WebFiles {
    /// What this binary embedded, and `dir` for anything else.
    pub fn new(dir: Option<PathBuf>) -> Self {
        WebFiles {
            embedded: EMBEDDED,
            dir,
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

    /// The file at `path` (relative, `/`-separated), if there is one. Paths that climb out
    /// of the folder (`..`, absolute, backslashes) are never read.
    pub fn get(&self, path: &str) -> Option<std::borrow::Cow<'static, [u8]>> {
        if let Some((_, bytes)) = self.embedded.iter().find(|(p, _)| *p == path) {
            return Some(std::borrow::Cow::Borrowed(bytes));
        }
        let safe = !path.is_empty()
            && !path.contains('\\')
            && path
                .split('/')
                .all(|part| !part.is_empty() && part != "." && part != "..");
        if !safe {
            return None;
        }
        let file = self.dir.as_ref()?.join(path);
        std::fs::read(file).ok().map(std::borrow::Cow::Owned)
    }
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

/// Gzipped copies of files, made on the first request for each and kept.
#[derive(Clone, Debug, Default)]
pub struct GzipCache(
    std::sync::Arc<std::sync::Mutex<std::collections::HashMap<String, std::sync::Arc<Vec<u8>>>>>,
);

impl GzipCache {
    /// `bytes` gzipped, from the cache under `key` when already made.
    pub fn get(&self, key: &str, bytes: &[u8]) -> std::sync::Arc<Vec<u8>> {
        if let Some(z) = self.0.lock().expect("the gzip cache").get(key) {
            return z.clone();
        }
        let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        let z = std::io::Write::write_all(&mut encoder, bytes)
            .and_then(|()| encoder.finish())
            .map(std::sync::Arc::new)
            .unwrap_or_else(|_| std::sync::Arc::new(Vec::new()));
        self.0
            .lock()
            .expect("the gzip cache")
            .insert(key.to_string(), z.clone());
        z
    }
}

/// A file's response: gzipped when the client takes gzip and the type compresses well
/// (not for images), else as it is.
pub fn file_response(
    cache: &GzipCache,
    headers: &HeaderMap,
    key: &str,
    content_type: &'static str,
    bytes: &[u8],
) -> Response {
    let takes_gzip = headers
        .get(header::ACCEPT_ENCODING)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|e| e.trim().starts_with("gzip")));
    let compresses = !content_type.starts_with("image/") && bytes.len() > 512;
    if takes_gzip && compresses {
        let z = cache.get(key, bytes);
        if !z.is_empty() {
            return (
                [
                    (header::CONTENT_TYPE, content_type),
                    (header::CONTENT_ENCODING, "gzip"),
                    (header::VARY, "accept-encoding"),
                ],
                z.as_ref().clone(),
            )
                .into_response();
        }
    }
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::VARY, "accept-encoding"),
        ],
        bytes.to_vec(),
    )
        .into_response()
}

/// Any path no route took: a web client file, or 404.
pub async fn serve(State(state): State<crate::AppState>, uri: Uri, headers: HeaderMap) -> Response {
    let path = uri.path().trim_start_matches('/');
    match state.web.get(path) {
        Some(bytes) => file_response(&state.gzip, &headers, path, content_type(path), &bytes),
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
        let web = WebFiles {
            embedded: TABLE,
            dir: Some(dir.clone()),
        };
        assert_eq!(web.get("web_client.js").as_deref(), Some(&b"export {}"[..]));
        assert_eq!(web.get("a/b.wasm").as_deref(), Some(&b"\0asm"[..]));
        assert_eq!(web.get("extra.js").as_deref(), Some(&b"// on disk"[..]));
        for evil in [
            "../Cargo.toml",
            "a/../../x",
            "/etc/passwd",
            "a\\..\\b",
            "",
            "a//b",
        ] {
            assert!(web.get(evil).is_none(), "{evil}");
        }
        assert_eq!(content_type("x/web_client_bg.wasm"), "application/wasm");
        assert!(web.describe().starts_with("web client embedded (2 files"));
        // Gzip round trip, made once.
        let cache = GzipCache::default();
        let text = "hempster ".repeat(200);
        let z = cache.get("t", text.as_bytes());
        assert!(z.len() < text.len() / 10);
        let mut back = String::new();
        std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(&z[..]), &mut back)
            .unwrap();
        assert_eq!(back, text);
        assert!(std::sync::Arc::ptr_eq(&z, &cache.get("t", b"ignored")));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
