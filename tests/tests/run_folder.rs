//! The run folder reproduces its run: `scene.toml` holds the scene as it ran (every key, the
//! command line's `--steps` folded in) and `coupler run DIR/scene.toml` ends with the same
//! `state_hash`; `plan.txt` is the plan of `summary.json`; `summary.json` names the solvers
//! with their versions, the coupler's and the protocol's versions.

use fsi_tests::harness::Watchdog;
use fsi_tests::real::{read_summary, CouplerProc, Scratch};
use std::path::Path;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(60);

fn run_ok(args: &[&str], s: &Scratch, tag: &str) {
    let (status, stdout, stderr) = CouplerProc::run(args, &s.dir, tag, LIMIT);
    assert!(
        status.success(),
        "coupler {args:?}: {status}\n{stdout}\n{stderr}"
    );
}

#[test]
fn a_run_is_reproduced_from_its_folder() {
    let _dog = Watchdog::new("run-folder", Duration::from_secs(120));
    let s = Scratch::new("run-folder");
    // A scene that resolves values (dt, penalty, mesh and gap derived, steps from end_time),
    // run with --steps.
    let scene = s.path("resolving.toml");
    std::fs::write(
        &scene,
        "name = \"resolving\"\n[run]\nend_time = 1.0e-3\nhistory_every = 7\n[gas]\nkappa = 1.667\ngas_constant = 2077.0\n",
    )
    .unwrap();
    let (a, b) = (s.path("A"), s.path("B"));
    let (a_str, b_str) = (a.to_str().unwrap(), b.to_str().unwrap());
    run_ok(
        &[
            "run",
            scene.to_str().unwrap(),
            "--out",
            a_str,
            "--steps",
            "150",
            "--no-visual",
        ],
        &s,
        "A",
    );
    let copy = a.join("scene.toml");
    let text = std::fs::read_to_string(&copy).expect("scene.toml in the run folder");
    for key in [
        "history_every = 7",
        "steps = 150",
        "[film]",
        "[sph]",
        "[contact]",
        "penalty = ",
        "self_contact = ",
        "segments_around = ",
    ] {
        assert!(text.contains(key), "scene.toml lacks {key:?}:\n{text}");
    }
    run_ok(
        &["run", copy.to_str().unwrap(), "--out", b_str, "--no-visual"],
        &s,
        "B",
    );
    let (sa, sb) = (read_summary(&a), read_summary(&b));
    assert_eq!(sa["status"], "ok");
    assert_eq!(sa["steps"], 150);
    assert_eq!(sb["steps"], 150);
    assert_eq!(sa["dt"], sb["dt"]);
    assert_eq!(
        sa["state_hash"], sb["state_hash"],
        "the run from its scene.toml differs"
    );
    // plan.txt is the summary's plan.
    let plan = std::fs::read_to_string(a.join("plan.txt")).expect("plan.txt");
    let lines: Vec<&str> = plan.lines().collect();
    let from_summary: Vec<&str> = sa["plan"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert!(!lines.is_empty());
    assert_eq!(lines, from_summary);
    // Solvers with versions, and the versions of the coupler and protocol.
    let version = env!("CARGO_PKG_VERSION");
    assert_eq!(
        sa["fluid_solver"],
        format!("fluid-proc sph {version}").as_str()
    );
    assert_eq!(
        sa["structure_solver"],
        format!("struct-proc membrane {version}").as_str()
    );
    assert_eq!(sa["coupler_version"], version);
    assert_eq!(sa["protocol_version"], protocol::PROTOCOL_VERSION);
    assert!(Path::new(b_str).join("scene.toml").is_file());
}
