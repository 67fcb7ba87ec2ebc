//! Locating the workspace's programs from an integration test, and scratch folders.
//!
//! Tests of this package cannot use `CARGO_BIN_EXE_…` for other packages' binaries; they live
//! next to the test executable's `deps/` folder (`target/<profile>/coupler`, …). `.ci/run`
//! builds them (`cargo build --release --workspace --all-targets`) before running the tests.

use std::path::PathBuf;

/// `target/<profile>/` of the running test.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("deps folder");
    deps.parent().expect("profile folder").to_path_buf()
}

/// Path of a workspace binary (`coupler`, `fluid-proc`, `struct-proc`) or example
/// (`examples/spring_film`); panics with the build command to run when it is missing.
pub fn workspace_binary(name: &str) -> PathBuf {
    let p = profile_dir().join(name);
    assert!(
        p.is_file(),
        "{} is missing: build it first with `cargo build --release --workspace --all-targets`",
        p.display()
    );
    p
}

/// A fresh, empty scratch folder for one test (under the target dir, removed first if present).
pub fn scratch_dir(test: &str) -> PathBuf {
    let d = profile_dir()
        .join("test-scratch")
        .join(format!("{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch folder");
    d
}

/// Entries of /dev/shm whose name contains `fragment` (e.g. a run's prefix).
pub fn shm_entries(fragment: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .filter(|n| n.contains(fragment))
                .collect()
        })
        .unwrap_or_default()
}
