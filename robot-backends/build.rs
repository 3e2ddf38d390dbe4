//! Bakes the Python venv location and libpython's rpath into the binaries, and embeds every
//! MJCF file under `models/` so the program loads its robots from any working directory.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn collect(dir: &Path, root: &Path, out: &mut Vec<(String, PathBuf)>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            collect(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "xml") {
            let rel = path
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            out.push((rel, path));
        }
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let workspace = manifest.parent().unwrap().to_path_buf();

    println!("cargo:rerun-if-env-changed=MANTIS_VENV");
    let venv = std::env::var("MANTIS_VENV").map_or_else(|_| workspace.join(".venv"), PathBuf::from);
    println!("cargo:rustc-env=MANTIS_VENV_DEFAULT={}", venv.display());

    pyo3_build_config::add_libpython_rpath_link_args();

    let models = manifest.join("models");
    println!("cargo:rerun-if-changed={}", models.display());
    let mut files = Vec::new();
    collect(&models, &models, &mut files);
    let mut src = String::from("/// Every MJCF file under `models/`, by path relative to it.\n");
    src.push_str("pub static MODEL_FILES: &[(&str, &str)] = &[\n");
    for (rel, path) in &files {
        println!("cargo:rerun-if-changed={}", path.display());
        writeln!(
            src,
            "    ({rel:?}, include_str!({:?})),",
            path.display().to_string()
        )
        .unwrap();
    }
    src.push_str("];\n");
    // Directories too, so adding a file to an existing folder triggers a rebuild.
    for dir in ["robots", "scenes"] {
        println!("cargo:rerun-if-changed={}", models.join(dir).display());
    }
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("model_files.rs");
    std::fs::write(out, src).unwrap();
}
