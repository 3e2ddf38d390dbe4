// Shared by the build scripts of every package whose binaries or tests start the embedded
// interpreter: bake the venv interpreter's library folder into the run path, so the loader
// does not pick the system's own libpython (PROBES.md). Only `mantis-backends` links pyo3;
// the others ask the same interpreter for its LIBDIR instead of depending on pyo3-build-config.
fn python_rpath() {
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    println!("cargo:rerun-if-env-changed=MANTIS_VENV");
    let python = std::env::var("PYO3_PYTHON").ok().or_else(|| {
        let venv = std::env::var("MANTIS_VENV").ok().unwrap_or_else(|| {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
            let root = root.ancestors().find(|p| p.join(".venv").exists()).unwrap_or(root);
            root.join(".venv").display().to_string()
        });
        Some(format!("{venv}/bin/python"))
    });
    let Some(python) = python else { return };
    let out = std::process::Command::new(&python)
        .args(["-c", "import sysconfig; print(sysconfig.get_config_var('LIBDIR') or '')"])
        .output();
    if let Ok(out) = out {
        let libdir = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if !libdir.is_empty() {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{libdir}");
        }
    }
}
