//! The binary embeds Python (through mantis-backends): see build/python_rpath.rs.
include!("build/python_rpath.rs");

fn main() {
    python_rpath();
}
