//! Links Debian's libmujoco (2.2.2); the bindings themselves are pre-generated (see README.md).
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rustc-link-lib=dylib=mujoco");
}
