//! `coupler run --structure CMD` refuses a command that is not a structure participant, with a
//! clear message and within seconds: the real `coupler` binary is run with
//! `--structure <cmd> --steps 5 --out <tmp>` and must exit non-zero, write `summary.json` with
//! `status = "failed"` and a message naming the structure program, finish well within 15 s
//! (the coupler gives a started program 10 s to say Hello), and leave neither shared memory of
//! its run nor a process behind.
//!
//! A structure participant that answers its setup with a reply the coupler cannot trust (the
//! `--rogue-film LIE` mode of `scripted_participant`, a rigid film truthful in everything else)
//! is refused the same way, before step 0: `status = "failed"`, `steps = 0`, a message naming
//! the solver with its version, the field of the reply, the value and what was expected, and a
//! printout without the audit lines of a run that never started. One test per refusal; the
//! truthful reply (`--rogue-film none`) runs to `status = "ok"`.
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

/// What a refused run left: exit status, `summary.json`, stdout, stderr, wall time, files.
struct Refused {
    status: ExitStatus,
    summary: serde_json::Value,
    stdout: String,
    stderr: String,
    elapsed: Duration,
    /// The names of the files the run left in its folder.
    files: Vec<String>,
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
    refused_with(name, structure, &[])
}

/// [`refused`] with more arguments for `coupler run`.
fn refused_with(name: &str, structure: &str, more: &[&str]) -> Refused {
    let r = run_coupler(name, structure, more);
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
    r
}

/// Runs the coupler as [`refused`] does and collects what it left, asserting only that nothing
/// of its run is left in shared memory and no process of its run is alive.
fn run_coupler(name: &str, structure: &str, more: &[&str]) -> Refused {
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
        ])
        .args(more)
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the coupler");
    // The run prefix is fsi_<coupler pid in hex>_… (RunPrefix::unique in the coupler process).
    let run_prefix = format!("fsi_{:x}_", child.id());
    let stdout_pipe = child.stdout.take();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut o) = stdout_pipe {
            let _ = o.read_to_string(&mut s);
        }
        s
    });
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    let status = child.wait().expect("wait for the coupler");
    let stdout = reader.join().unwrap_or_default();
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
    let mut files: Vec<String> = std::fs::read_dir(&out)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    let _ = std::fs::remove_dir_all(&out);
    let r = Refused {
        status,
        summary,
        stdout,
        stderr,
        elapsed,
        files,
    };
    eprintln!(
        "{name}: coupler exit {}, {:.2} s, message: {}",
        r.status,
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

/// `coupler run --structure "scripted_participant --rogue-film LIE"`: refused at setup, before
/// step 0, with a message naming the solver and its version and every one of `needles`; no
/// state was audited, so the printout has no audit lines and the folder no history.
fn rogue(lie: &str, needles: &[&str]) {
    let scripted = env!("CARGO_BIN_EXE_scripted_participant");
    let name = format!("rogue-{lie}");
    let r = refused(&name, &format!("{scripted} --rogue-film {lie}"));
    let solver = format!("rogue_film {}", env!("CARGO_PKG_VERSION"));
    let mut all = vec!["structure participant", solver.as_str(), "at setup"];
    all.extend_from_slice(needles);
    assert_names(&name, &r, &all);
    assert_eq!(r.summary["steps"], 0, "{name}: {}", r.summary);
    assert_eq!(r.summary["structure_solver"], solver.as_str(), "{name}");
    assert!(
        !r.files.iter().any(|f| f == "history.csv"),
        "{name}: a refused run wrote {:?}",
        r.files
    );
    assert!(
        r.stdout.contains("status       failed") && !r.stdout.contains("audit"),
        "{name}: printout of a run that never started:\n{}",
        r.stdout
    );
}

#[test]
fn a_truthful_rogue_film_runs_to_the_end() {
    // The control for the refusals below: the same participant with a true reply is accepted.
    let scripted = env!("CARGO_BIN_EXE_scripted_participant");
    let r = run_coupler("rogue-none", &format!("{scripted} --rogue-film none"), &[]);
    assert!(r.status.success(), "{}\n{}", r.summary, r.stderr);
    assert_eq!(r.summary["status"], "ok");
    assert_eq!(r.summary["steps"], 5);
    assert!(r.stdout.contains("audit"), "{}", r.stdout);
    for f in ["history.csv", "plan.txt", "scene.toml", "summary.json"] {
        assert!(r.files.iter().any(|x| x == f), "{f} not in {:?}", r.files);
    }
}

#[test]
fn a_reply_claiming_more_nodes_than_the_mesh_is_refused() {
    rogue("points", &["`points` = 1521", "expected 521", "mesh nodes"]);
}

#[test]
fn a_reply_claiming_no_elements_is_refused() {
    rogue(
        "elements",
        &["`secondary` = 0", "expected 1020", "triangles"],
    );
}

#[test]
fn a_reply_mesh_with_an_index_out_of_range_is_refused() {
    rogue("index", &["`mesh.triangles[7]`", "521", "0..521"]);
}

#[test]
fn a_reply_with_a_nan_stable_step_is_refused() {
    rogue("stable-dt", &["`stable_dt` = NaN", "finite time step > 0"]);
}

#[test]
fn a_reply_with_no_sub_steps_is_refused() {
    rogue("substeps", &["`substeps` = 0", "at least 1"]);
}

#[test]
fn a_reply_without_the_mesh_the_film_needs_is_refused() {
    rogue(
        "no-mesh",
        &["`mesh` = None", "the mesh the participant simulates"],
    );
}

#[test]
fn a_reply_with_a_non_finite_initial_energy_is_refused() {
    rogue("energy", &["`initial.kinetic_energy` = NaN", "finite"]);
}

#[test]
fn a_reply_with_work_done_before_the_start_is_refused() {
    rogue("work", &["`initial.external_work` = 1e0", "expected 0"]);
}

#[test]
fn a_run_with_checkpoints_refuses_a_participant_without_the_capability() {
    let scripted = env!("CARGO_BIN_EXE_scripted_participant");
    let r = refused_with(
        "no-checkpoint",
        &format!("{scripted} --rogue-film none --no-checkpoint"),
        &["--checkpoint-every", "2"],
    );
    let solver = format!("rogue_film {}", env!("CARGO_PKG_VERSION"));
    assert_names(
        "no-checkpoint",
        &r,
        &[&solver, "at setup", "\"checkpoint\"", "--checkpoint-every"],
    );
    assert_eq!(r.summary["steps"], 0);
}

#[test]
fn in_process_with_an_external_command_is_refused_before_the_run() {
    // Both ways of naming a command: --structure, and the scene's [structure] command.
    let dir = out_dir("in-process");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("external.toml");
    std::fs::write(
        &scene,
        "name = \"external\"\n[structure]\ncommand = \"my-solver --fast\"\n",
    )
    .unwrap();
    let out = dir.join("out");
    let cases: [(Vec<&str>, &str, &str); 2] = [
        (
            vec!["--structure", "my-solver --fast"],
            "(--structure)",
            "--structure",
        ),
        (
            vec![scene.to_str().unwrap()],
            "(the scene's [structure] command)",
            "scene",
        ),
    ];
    for (args, from, tag) in cases {
        let o = Command::new(workspace_binary("coupler"))
            .args(["run", "--in-process", "--steps", "3", "--out"])
            .arg(&out)
            .args(&args)
            .stdin(Stdio::null())
            .output()
            .expect("run the coupler");
        let stderr = String::from_utf8_lossy(&o.stderr);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(2), "{tag}: {stderr}");
        assert!(
            stderr.contains("'my-solver --fast'")
                && stderr.contains(from)
                && stderr.contains("drop --in-process, or the command"),
            "{tag}: {stderr}"
        );
        assert!(
            stdout.is_empty(),
            "{tag}: printout of a refused run: {stdout}"
        );
        assert!(!out.exists(), "{tag}: a refused run made its folder");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
