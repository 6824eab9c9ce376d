//! The one build script of every crate whose binaries or tests link MuJoCo (through
//! devvfs-envs): it gives them the run-time search path of MuJoCo's shared library, which
//! scripts/setup.sh puts in .deps/mujoco/lib (.cargo/config.toml names it).
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
