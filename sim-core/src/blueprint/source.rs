//! Where blueprint files come from (the file system, or memory where there is none), and how a
//! `file="..."` reference inside one blueprint finds another.

use std::collections::BTreeMap;

/// Something blueprint files can be read from, by '/'-separated path.
pub trait BlueprintSource {
    /// The contents of the file at `path`, or `None` if there is no such file.
    fn read(&self, path: &str) -> Option<String>;
}

/// Reads blueprints from the real file system; relative paths are relative to the process's
/// working directory. Bytes that are not UTF-8 are replaced by U+FFFD.
#[derive(Clone, Copy, Debug, Default)]
pub struct FsSource;

impl BlueprintSource for FsSource {
    fn read(&self, path: &str) -> Option<String> {
        let bytes = std::fs::read(path).ok()?;
        Some(match String::from_utf8(bytes) {
            Ok(text) => text,
            Err(e) => String::from_utf8_lossy(e.as_bytes()).into_owned(),
        })
    }
}

/// Blueprints held in memory (for WASM, where there is no file system, and for tests): a map
/// from normalized path to file contents.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MemorySource {
    /// Normalized path (see [`normalize_path`]) to contents.
    pub files: BTreeMap<String, String>,
}

impl MemorySource {
    /// An empty source.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) the file at `path`; the path is normalized first.
    pub fn insert(&mut self, path: &str, contents: impl Into<String>) {
        self.files.insert(normalize_path(path), contents.into());
    }

    /// Builder form of [`MemorySource::insert`].
    pub fn with(mut self, path: &str, contents: impl Into<String>) -> Self {
        self.insert(path, contents);
        self
    }
}

impl BlueprintSource for MemorySource {
    fn read(&self, path: &str) -> Option<String> {
        self.files.get(&normalize_path(path)).cloned()
    }
}

/// `path` with '/' separators, without empty and `.` segments, and with each `..` removing the
/// segment before it (leading `..` of a relative path are kept; at the root of an absolute
/// path they are dropped). `\` is read as a separator too.
pub fn normalize_path(path: &str) -> String {
    let path = path.replace('\\', "/");
    let absolute = path.starts_with('/');
    let mut parts: Vec<&str> = Vec::new();
    for segment in path.split('/') {
        match segment {
            "" | "." => {}
            ".." => {
                if parts.last().is_some_and(|p| *p != "..") {
                    parts.pop();
                } else if !absolute {
                    parts.push("..");
                }
            }
            s => parts.push(s),
        }
    }
    let joined = parts.join("/");
    if absolute {
        format!("/{joined}")
    } else {
        joined
    }
}

/// The directory of a normalized path: `""` for a bare file name, `"/"` for a file at the root.
fn directory_of(path: &str) -> String {
    match path.rfind('/') {
        Some(0) => "/".to_string(),
        Some(i) => path[..i].to_string(),
        None => String::new(),
    }
}

/// The directory above `dir`, or `None` at the top (`""`, `"/"`, or a path of `..`).
fn parent_dir(dir: &str) -> Option<String> {
    if dir.is_empty() || dir == "/" || dir == ".." || dir.ends_with("/..") {
        return None;
    }
    Some(directory_of(dir))
}

fn join(dir: &str, relative: &str) -> String {
    if dir.is_empty() {
        normalize_path(relative)
    } else {
        normalize_path(&format!("{dir}/{relative}"))
    }
}

/// The paths a reference `relative` inside the file `from` may name, most likely first: the
/// reference taken relative to the directory of `from`, then relative to each ancestor of that
/// directory in turn. An absolute reference names only itself.
pub fn candidate_paths(from: &str, relative: &str) -> Vec<String> {
    let relative = relative.replace('\\', "/");
    if relative.starts_with('/') {
        return vec![normalize_path(&relative)];
    }
    let mut out: Vec<String> = Vec::new();
    let mut dir = Some(directory_of(&normalize_path(from)));
    while let Some(d) = dir {
        let candidate = join(&d, &relative);
        if !out.contains(&candidate) {
            out.push(candidate);
        }
        dir = parent_dir(&d);
    }
    out
}

/// Finds the file a reference `relative` inside `from` names (see [`candidate_paths`]) and
/// reads it: `Ok((path, contents))`, or `Err(every path tried)`.
pub fn resolve(
    source: &dyn BlueprintSource,
    from: &str,
    relative: &str,
) -> Result<(String, String), Vec<String>> {
    let candidates = candidate_paths(from, relative);
    for path in &candidates {
        if let Some(text) = source.read(path) {
            return Ok((path.clone(), text));
        }
    }
    Err(candidates)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_normalized_to_forward_slashes_without_dot_segments() {
        assert_eq!(normalize_path("a/./b//c.xml"), "a/b/c.xml");
        assert_eq!(normalize_path("a\\b\\c.xml"), "a/b/c.xml");
        assert_eq!(normalize_path("a/b/../c.xml"), "a/c.xml");
        assert_eq!(normalize_path("../a/../../b.xml"), "../../b.xml");
        assert_eq!(normalize_path("/x/../../y.xml"), "/y.xml");
        assert_eq!(normalize_path("./c.xml"), "c.xml");
    }

    #[test]
    fn references_are_tried_from_the_containing_directory_upward() {
        assert_eq!(
            candidate_paths("blueprints/Cars/A.xml", "Cars/Blueprints/p917.xml"),
            vec![
                "blueprints/Cars/Cars/Blueprints/p917.xml",
                "blueprints/Cars/Blueprints/p917.xml",
                "Cars/Blueprints/p917.xml",
            ]
        );
        assert_eq!(
            candidate_paths("/srv/bp/A.xml", "../w.xml"),
            vec!["/srv/w.xml", "/w.xml"]
        );
        assert_eq!(candidate_paths("A.xml", "/abs/w.xml"), vec!["/abs/w.xml"]);
    }

    #[test]
    fn an_assembly_at_the_top_finds_files_below_it() {
        let source = MemorySource::new().with("blueprints/Cars/Blueprints/p917.xml", "car");
        let (path, text) = resolve(
            &source,
            "blueprints/CarAssembly1.xml",
            "Cars/Blueprints/p917.xml",
        )
        .unwrap();
        assert_eq!(path, "blueprints/Cars/Blueprints/p917.xml");
        assert_eq!(text, "car");
    }

    #[test]
    fn a_file_in_a_subdirectory_finds_a_reference_in_an_ancestor() {
        let source = MemorySource::new().with("bp/Cars/Blueprints/w.xml", "wheel");
        let (path, _) = resolve(
            &source,
            "bp/Cars/Blueprints/car.xml",
            "Cars/Blueprints/w.xml",
        )
        .expect("found via the ancestor bp/");
        assert_eq!(path, "bp/Cars/Blueprints/w.xml");
    }

    #[test]
    fn a_missing_reference_lists_every_path_tried() {
        let source = MemorySource::new();
        let tried = resolve(&source, "a/b.xml", "c.xml").unwrap_err();
        assert_eq!(tried, vec!["a/c.xml", "c.xml"]);
    }

    #[test]
    fn memory_source_reads_with_normalized_paths() {
        let source = MemorySource::new().with("./x/../y.xml", "y");
        assert_eq!(source.read("y.xml").as_deref(), Some("y"));
        assert_eq!(source.read("a/../y.xml").as_deref(), Some("y"));
        assert_eq!(source.read("z.xml"), None);
    }

    #[test]
    fn fs_source_reads_real_files_and_reports_missing_ones() {
        let dir = std::env::temp_dir().join(format!("hempster-bp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("t.xml");
        std::fs::write(&file, "<HH/>").unwrap();
        let path = file.to_string_lossy().replace('\\', "/");
        assert_eq!(FsSource.read(&path).as_deref(), Some("<HH/>"));
        assert_eq!(FsSource.read(&format!("{path}.missing")), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
