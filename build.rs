//! The binary embeds Python: bake the interpreter's library folder into its run path so the
//! loader does not pick the system's own libpython (PROBES.md).
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
