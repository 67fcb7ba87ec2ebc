//! The committed header `include/fsi_participant.h` is what cbindgen generates from the crate
//! (with `cbindgen.toml`): a change of the C ABI that is not in the header fails here. To
//! regenerate it after a change, run this test with `FSI_BLESS=1`.

use std::path::Path;

#[test]
fn the_committed_header_is_cbindgens_output() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_crate(dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    let path = dir.join("include/fsi_participant.h");
    if std::env::var_os("FSI_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write the header");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is not cbindgen's output for the crate; regenerate it with \
         FSI_BLESS=1 cargo test -p fsi-participant-capi --test header\n--- generated ---\n{generated}",
        path.display()
    );
    for name in [
        "fsi_structure_main",
        "FsiStructureCallbacks",
        "FsiDiagnostics",
        "fsi_plan_add",
        "FSI_ERROR_SETUP",
    ] {
        assert!(generated.contains(name), "the header lacks {name}");
    }
}

/// The constants the header gives C are the protocol's.
#[test]
fn the_constants_are_the_protocols() {
    assert_eq!(
        fsi_participant::FSI_FLAG_FINAL,
        protocol::participant::flags::FINAL
    );
    assert_eq!(
        std::mem::size_of::<fsi_participant::FsiError>(),
        fsi_participant::FSI_ERROR_MESSAGE_BYTES
    );
}
