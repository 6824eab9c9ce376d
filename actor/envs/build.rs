//! Lets this crate's binaries and test binaries find MuJoCo's shared library at run time, and
//! points the crate at Gymnasium's model files; both are put in place by scripts/setup.sh.
use std::path::Path;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let lib_dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR").unwrap_or_default();
    if !Path::new(&lib_dir).join("libmujoco.so").exists() {
        panic!("MuJoCo's shared library is missing from {lib_dir:?}: run scripts/setup.sh first");
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{lib_dir}");

    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap();
    let assets = Path::new(&manifest).join("../../.deps/gymnasium-assets");
    let humanoid = assets.join("humanoid.xml");
    if !humanoid.exists() {
        panic!("Gymnasium's humanoid.xml is missing from {}: run scripts/setup.sh first", assets.display());
    }
    println!("cargo::rerun-if-changed={}", humanoid.display());
    println!("cargo::rustc-env=DEVVFS_HUMANOID_XML={}", humanoid.canonicalize().unwrap().display());
}
