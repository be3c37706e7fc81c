//! Embeds the web client in the binary when `HEMPSTER_WEB_DIR` names its build (`cargo xtask
//! dist` and `cargo xtask run` set it to `target/wasm-web`): every file under it becomes a
//! static byte slice, served by its path under `/`. Without it the table is empty and the server
//! reads the files from disk (`hempster serve --web DIR`).

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn main() {
    println!("cargo:rerun-if-env-changed=HEMPSTER_WEB_DIR");
    let mut table = String::from("/// Embedded web client files: (path, bytes).\n");
    table.push_str("pub static EMBEDDED: &[(&str, &[u8])] = &[\n");
    if let Ok(dir) = std::env::var("HEMPSTER_WEB_DIR") {
        let dir = PathBuf::from(dir);
        println!("cargo:rerun-if-changed={}", dir.display());
        let mut found = Vec::new();
        files(&dir, &mut found);
        found.sort();
        if found.is_empty() {
            println!(
                "cargo:warning=HEMPSTER_WEB_DIR={} holds no files; nothing embedded",
                dir.display()
            );
        }
        for path in found {
            println!("cargo:rerun-if-changed={}", path.display());
            let name = path
                .strip_prefix(&dir)
                .expect("under the folder")
                .to_string_lossy()
                .replace('\\', "/");
            let absolute = std::fs::canonicalize(&path).expect("a file just listed");
            table.push_str(&format!(
                "    ({name:?}, include_bytes!({:?})),\n",
                absolute.display().to_string()
            ));
        }
    }
    table.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(out.join("web_assets.rs"), table).expect("writing the asset table");
}
