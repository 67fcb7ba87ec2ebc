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

/// The C example participant (`protocol/capi/examples/spring_net.c`), compiled with the
/// system's `cc` against the committed header `protocol/capi/include/fsi_participant.h` and the
/// static library cargo built (`target/<profile>/libfsi_participant.a`, from `cargo build
/// --workspace`), warnings as errors; once per test process, into
/// `target/<profile>/c-examples/spring_net` (written under a temporary name and renamed, so
/// that test processes compiling at once never run a half-written program).
pub fn c_example() -> PathBuf {
    static BUILT: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
            let capi = root.join("protocol/capi");
            // Built into deps/ with the tests (a dependency of this package) and copied up by
            // `cargo build`: the newer of the two.
            let lib = ["libfsi_participant.a", "deps/libfsi_participant.a"]
                .iter()
                .map(|f| profile_dir().join(f))
                .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
                .max()
                .map(|(_, p)| p)
                .unwrap_or_else(|| profile_dir().join("libfsi_participant.a"));
            if !lib.is_file() {
                return Err(format!(
                    "{} is missing: build it first with `cargo build --release --workspace --all-targets`",
                    lib.display()
                ));
            }
            let dir = profile_dir().join("c-examples");
            std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
            let out = dir.join("spring_net");
            let tmp = dir.join(format!(".spring_net.{}", std::process::id()));
            let o = std::process::Command::new("cc")
                .args(["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-I"])
                .arg(capi.join("include"))
                .arg(capi.join("examples/spring_net.c"))
                .arg(&lib)
                .args(["-lpthread", "-ldl", "-lm", "-lrt", "-o"])
                .arg(&tmp)
                .output()
                .map_err(|e| format!("cannot run the system's cc: {e}"))?;
            if !o.status.success() {
                return Err(format!(
                    "cc failed to build the C example ({}):\n{}",
                    o.status,
                    String::from_utf8_lossy(&o.stderr)
                ));
            }
            std::fs::rename(&tmp, &out).map_err(|e| e.to_string())?;
            Ok(out)
        })
        .clone()
        .unwrap_or_else(|e| panic!("{e}"))
}
