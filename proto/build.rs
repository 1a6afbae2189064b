//! Generates the rovis.v1 types, gRPC stubs, descriptor set (for reflection) and the
//! proto3-canonical JSON mapping (pbjson) from the .proto files listed below.

use std::{env, error::Error, fs, path::PathBuf};

/// Every contract file, listed explicitly so a new file is a deliberate change.
const PROTOS: &[&str] = &[
    "rovis/v1/common.proto",
    "rovis/v1/audit.proto",
    "rovis/v1/camera.proto",
    "rovis/v1/container.proto",
    "rovis/v1/inspection.proto",
    "rovis/v1/scene.proto",
    "rovis/v1/simulation.proto",
    "rovis/v1/vision.proto",
];

fn main() -> Result<(), Box<dyn Error>> {
    for proto in PROTOS {
        println!("cargo:rerun-if-changed={proto}");
    }
    let out_dir = PathBuf::from(env::var("OUT_DIR")?);
    let descriptor_path = out_dir.join("rovis_descriptor.bin");
    let build_server = env::var_os("CARGO_FEATURE_SERVER").is_some();

    // Type names (prost::Name) let the codec look a request's shape up in the descriptor set;
    // the codec checks requests on the wire before prost builds them (src/guard.rs).
    let mut prost_config = tonic_prost_build::Config::new();
    prost_config.enable_type_names();
    tonic_prost_build::configure()
        .build_server(build_server)
        .build_client(true)
        .codec_path("crate::guard::GuardedCodec")
        .file_descriptor_set_path(&descriptor_path)
        .compile_well_known_types(true)
        .extern_path(".google.protobuf", "::pbjson_types")
        .compile_with_config(prost_config, PROTOS, &["."])?;

    let descriptor_set = fs::read(&descriptor_path)?;
    // Emit fields with default values too (allowed by the proto3 JSON mapping): HMI and curl
    // users should see `"panDeg": 0.0`, not wonder where the field went.
    pbjson_build::Builder::new()
        .register_descriptors(&descriptor_set)?
        .emit_fields()
        .build(&[".rovis"])?;
    Ok(())
}
