//! This crate's binaries and tests link MuJoCo through devvfs-actor: give them its rpath
//! (see actor/build.rs; scripts/setup.sh installs the library).
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
