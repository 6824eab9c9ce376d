//! Generates the devvfs.v1 messages (prost) and the Learner service (tonic) with the vendored
//! protoc, so no system protoc is needed.
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let protoc = protoc_bin_vendored::protoc_bin_path()?;
    // prost-build reads PROTOC from the environment (a build script is single-threaded).
    std::env::set_var("PROTOC", protoc);
    println!("cargo::rerun-if-changed=devvfs/v1/runtime.proto");
    println!("cargo::rerun-if-changed=devvfs/v1/orchestrator.proto");
    // `bytes` fields as `Bytes`: a published policy is encoded once and shared by every stream.
    tonic_prost_build::configure().bytes(".devvfs.v1").compile_protos(&["devvfs/v1/runtime.proto", "devvfs/v1/orchestrator.proto"], &["."])?;
    Ok(())
}
