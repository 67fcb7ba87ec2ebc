//! `coupler run --structure CMD` refuses a command that is not a structure participant, with a
//! clear message and within seconds: the real `coupler` binary is run with
//! `--structure <cmd> --steps 5 --out <tmp>` and must exit non-zero, write `summary.json` with
//! `status = "failed"` and a message naming the structure program, finish well within 15 s
//! (the coupler gives a started program 10 s to say Hello), and leave neither shared memory of
//! its run nor a process behind.
//!
//! The coupler, `fluid-proc` and `struct-proc` come from `target/<profile>/` (built by
//! `cargo test --workspace` or `cargo build --workspace --all-targets`; a missing one fails with
//! the `cargo build` command that makes it).

use fsi_tests::binaries::workspace_binary;
use fsi_tests::harness::Watchdog;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Longest a refusal may take: the 10 s Hello deadline plus start-up and clean-up.
const REFUSAL_LIMIT: Duration = Duration::from_secs(15);

/// What a refused run left: exit status, `summary.json`, stderr, wall time.
struct Refused {
    status: ExitStatus,
    summary: serde_json::Value,
    stderr: String,
    elapsed: Duration,
}

impl Refused {
    fn message(&self) -> String {
        self.summary["message"]
            .as_str()
            .unwrap_or_default()
            .to_string()
    }
}

/// A fresh, empty output folder.
fn out_dir(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    std::env::temp_dir().join(format!(
        "fsi-refusal-{name}-{}-{nanos:x}",
        std::process::id()
    ))
}

/// Names in `dir` starting with `start`, recursively (iceoryx2 keeps node files one level down).
fn files_starting(dir: &Path, start: &str, depth: u32, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(start) {
            out.push(e.path());
        } else if depth > 0 && e.file_type().is_ok_and(|t| t.is_dir()) {
            files_starting(&e.path(), start, depth - 1, out);
        }
    }
}

/// Processes whose command line mentions `needle` (the coupler passes its run prefix to every
/// participant it starts).
fn processes_mentioning(needle: &str) -> Vec<String> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return found;
    };
    for e in entries.flatten() {
        if let Ok(cmdline) = std::fs::read(e.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(needle) {
                found.push(format!("{}: {cmdline}", e.file_name().to_string_lossy()));
            }
        }
    }
    found
}

/// Runs `coupler run --structure <structure> --steps 5 --out <tmp> --no-visual` and collects
/// what it left. Asserts the common promises: non-zero exit, status "failed", within the limit,
/// nothing of its run left in shared memory, no process of its run still alive.
fn refused(name: &str, structure: &str) -> Refused {
    let _dog = Watchdog::new(name, Duration::from_secs(60));
    let out = out_dir(name);
    let t0 = Instant::now();
    let mut child = Command::new(workspace_binary("coupler"))
        .args([
            "run",
            "--steps",
            "5",
            "--no-visual",
            "--structure",
            structure,
            "--out",
        ])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coupler");
    // The run prefix is fsi_<coupler pid in hex>_… (RunPrefix::unique in the coupler process).
    let run_prefix = format!("fsi_{:x}_", child.id());
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    let status = child.wait().expect("wait for the coupler");
    let elapsed = t0.elapsed();
    let summary_path = out.join("summary.json");
    let summary: serde_json::Value = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or_else(|| {
            panic!(
                "{name}: no readable {} after a refused run; coupler stderr:\n{stderr}",
                summary_path.display()
            )
        });
    let _ = std::fs::remove_dir_all(&out);
    let r = Refused {
        status,
        summary,
        stderr,
        elapsed,
    };
    eprintln!(
        "{name}: coupler exit {}, {:.2} s, message: {}",
        r.status,
        r.elapsed.as_secs_f64(),
        r.message()
    );
    assert!(
        !r.status.success(),
        "{name}: the coupler exited 0; stderr:\n{}",
        r.stderr
    );
    assert_eq!(
        r.summary["status"], "failed",
        "{name}: summary.json status; summary: {}",
        r.summary
    );
    assert!(
        r.elapsed < REFUSAL_LIMIT,
        "{name}: the refusal took {:.1} s (limit {REFUSAL_LIMIT:?}); message: {}",
        r.elapsed.as_secs_f64(),
        r.message()
    );
    let mut left = Vec::new();
    files_starting(Path::new("/dev/shm"), &run_prefix, 0, &mut left);
    files_starting(Path::new("/tmp/iceoryx2"), &run_prefix, 2, &mut left);
    assert!(left.is_empty(), "{name}: the refused run left {left:?}");
    // Participants are reaped before the coupler exits; allow the kernel a moment (a
    // watchdog: on a loaded machine a moment can be long).
    let t1 = Instant::now();
    let mut alive = processes_mentioning(&run_prefix);
    while !alive.is_empty() && t1.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(50));
        alive = processes_mentioning(&run_prefix);
    }
    assert!(
        alive.is_empty(),
        "{name}: processes of the refused run still alive: {alive:?}"
    );
    r
}

fn assert_names(name: &str, r: &Refused, needles: &[&str]) {
    let m = r.message();
    for n in needles {
        assert!(
            m.contains(n),
            "{name}: the message does not name {n:?}: {m}"
        );
    }
}

#[test]
fn a_program_that_exits_at_once_without_a_word_is_refused() {
    let r = refused("true", "true");
    assert_names("true", &r, &["'", "true", "structure"]);
}

#[test]
fn a_program_that_rejects_the_prefix_argument_is_refused() {
    // `sleep 100 --prefix P`: sleep refuses the unknown option and exits 1 at once.
    let r = refused("sleep", "sleep 100");
    assert_names("sleep", &r, &["sleep 100", "structure"]);
}

#[test]
fn a_program_that_never_connects_is_refused_at_the_hello_deadline() {
    // A live process that never opens the services: refused when the Hello deadline passes.
    let r = refused("silent", "sh -c 'exec sleep 100'");
    assert_names("silent", &r, &["exec sleep 100", "Hello"]);
}

#[test]
fn a_program_that_cannot_be_started_is_refused() {
    let r = refused("missing", "no-such-structure-solver-4711 --x");
    assert_names("missing", &r, &["no-such-structure-solver-4711"]);
}

#[test]
fn a_fluid_participant_in_the_structure_role_is_refused() {
    let fluid = workspace_binary("fluid-proc");
    let cmd = fluid.display().to_string();
    let r = refused("wrong-role", &cmd);
    assert_names("wrong-role", &r, &[&cmd, "structure"]);
}

#[test]
fn a_participant_of_another_protocol_version_is_refused_naming_both_versions() {
    let scripted = env!("CARGO_BIN_EXE_scripted_participant");
    let r = refused("version", &format!("{scripted} --mode wrong-version"));
    let ours = protocol::PROTOCOL_VERSION;
    assert_names(
        "version",
        &r,
        &[
            scripted,
            &format!("version {}", ours + 998),
            &format!("version {ours}"),
        ],
    );
}
