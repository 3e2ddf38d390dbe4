//! Tests of this crate start the embedded interpreter: see build/python_rpath.rs.
include!("../build/python_rpath.rs");

fn main() {
    python_rpath();
}
