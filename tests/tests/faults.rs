//! Faults during a real `coupler run` (the coupler, `fluid-proc` and `struct-proc` of
//! `target/<profile>/`): a participant killed (-9) or stopped (SIGSTOP) at a random step, the
//! coupler killed (-9), Ctrl-C, an output folder that cannot be written. Every case must end
//! with a clear message naming the process and the step, every process gone, and nothing of
//! the run left in `/dev/shm` or iceoryx2's folder. How long each takes is printed, and bounded
//! only by a watchdog ([`GONE`]): on a loaded machine a stopwatch bound flakes. The latency
//! itself is measured by `coupler bench dead-peer`.
//!
//! The fault time is random (seed printed; `FSI_TEST_SEED=<n>` replays it). This binary is a
//! child subreaper so that participants orphaned by a killed coupler become its children.

use fsi_tests::harness::Watchdog;
use fsi_tests::real::{
    become_subreaper, proc_stat, read_summary, running, signal, wait_for_file, wait_orphan,
    write_test_scene, CouplerProc, Rng, Scratch,
};
use std::time::{Duration, Instant};

/// Steps of a faulted run: far more than the run reaches before the fault (the paper scene
/// takes a few ms per step), so the fault always lands mid-run.
const STEPS: &str = "20000";
const SETUP_LIMIT: Duration = Duration::from_secs(20);
/// Watchdog of every wait for a process to end after a fault: a run that has not ended by then
/// hangs (the detection itself takes milliseconds, see `coupler bench dead-peer`).
const GONE: Duration = Duration::from_secs(30);

/// Starts `coupler run --out <scratch>/out --steps STEPS --no-visual extra…` and waits until
/// both participants run and the step loop has begun (history.csv exists), then a random
/// 20–400 ms more. Returns (coupler, fluid pid, structure pid).
fn start_mid_run(s: &Scratch, tag: &str, extra: &[&str]) -> (CouplerProc, u32, u32) {
    let scene = write_test_scene(&s.dir);
    let out = s.path("out");
    let (scene, out) = (scene.to_str().unwrap(), out.to_str().unwrap());
    let mut args = vec!["run", scene, "--out", out, "--steps", STEPS, "--no-visual"];
    args.extend_from_slice(extra);
    let mut c = CouplerProc::spawn(&args, &s.dir, tag);
    let fluid = c.participant("fluid-proc", SETUP_LIMIT);
    let structure = c.participant("struct-proc", SETUP_LIMIT);
    assert!(
        wait_for_file(&s.path("out/history.csv"), SETUP_LIMIT),
        "the run did not start its step loop: {}",
        c.stderr()
    );
    let mut rng = Rng::from_env_or_clock(tag);
    std::thread::sleep(Duration::from_millis(rng.range(20, 400)));
    assert!(
        !c.exited(),
        "the run ended before the fault: {}",
        c.stderr()
    );
    (c, fluid, structure)
}

/// The step named in a message "… at step N …".
fn step_in(message: &str) -> u64 {
    let at = message
        .find("at step ")
        .unwrap_or_else(|| panic!("message names no step: '{message}'"));
    message[at + 8..]
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect::<String>()
        .parse()
        .unwrap_or_else(|_| panic!("no step number in '{message}'"))
}

/// Asserts summary.json says "failed", names `process` and a step consistent with `steps`
/// done; returns the message.
fn failed_summary(s: &Scratch, process: &str) -> String {
    let sum = read_summary(&s.path("out"));
    let message = sum["message"].as_str().unwrap().to_string();
    assert_eq!(sum["status"], "failed", "{sum}");
    assert!(
        message.contains(process),
        "message does not name the {process}: '{message}'"
    );
    let step = step_in(&message);
    let done = sum["steps"].as_u64().unwrap();
    assert!(step > 0, "fault before the first step? '{message}'");
    assert_eq!(
        step, done,
        "message names step {step} but summary.json says {done} steps done: '{message}'"
    );
    message
}

fn assert_no_ipc_files(c: &CouplerProc) {
    let left = c.ipc_leftovers();
    assert!(left.is_empty(), "files of the run left behind: {left:?}");
}

fn kill_participant(victim: &str) {
    let _dog = Watchdog::new(victim, Duration::from_secs(60));
    let s = Scratch::new(&format!("kill-{victim}"));
    let (mut c, fluid, structure) = start_mid_run(&s, victim, &[]);
    let (dead, other) = if victim == "fluid-proc" {
        (fluid, structure)
    } else {
        (structure, fluid)
    };
    signal(dead, libc::SIGKILL);
    let t0 = Instant::now();
    let status = c
        .wait_exit(GONE)
        .unwrap_or_else(|| panic!("coupler still runs {GONE:?} after {victim} was killed"));
    eprintln!(
        "{victim} killed: coupler exited after {:?} with {status}",
        t0.elapsed()
    );
    assert!(!status.success());
    let role = if victim == "fluid-proc" {
        "fluid process"
    } else {
        "structure process"
    };
    let message = failed_summary(&s, role);
    assert!(
        message.contains("SIGKILL"),
        "message does not say how it died: '{message}'"
    );
    eprintln!("summary message: {message}");
    assert!(
        !running(other),
        "the other participant ({other}) still runs"
    );
    assert!(!running(dead));
    assert_no_ipc_files(&c);
}

#[test]
fn fluid_killed_mid_run_fails_the_run() {
    kill_participant("fluid-proc");
}

#[test]
fn structure_killed_mid_run_fails_the_run() {
    kill_participant("struct-proc");
}

#[test]
fn a_stopped_participant_is_reported_at_the_step_deadline_and_killed() {
    let _dog = Watchdog::new("sigstop", Duration::from_secs(60));
    let s = Scratch::new("sigstop");
    let (mut c, fluid, structure) = start_mid_run(&s, "sigstop", &["--step-timeout", "2"]);
    signal(fluid, libc::SIGSTOP);
    let t0 = Instant::now();
    let status = c.wait_exit(GONE);
    // Whatever happened, never leave a stopped process behind.
    signal(fluid, libc::SIGCONT);
    let status = status
        .unwrap_or_else(|| panic!("coupler still runs {GONE:?} after fluid-proc was stopped"));
    let took = t0.elapsed();
    eprintln!("fluid-proc stopped: coupler exited after {took:?} with {status}");
    // A stopped process is alive: only the deadline can end the wait. The wait began when the
    // step was sent, at most one step (milliseconds; much less than the margin of 1 s even on a
    // loaded machine) before the stop.
    assert!(
        took >= Duration::from_secs(1),
        "exited {took:?} after the stop, long before the 2 s deadline"
    );
    assert!(!status.success());
    let message = failed_summary(&s, "fluid process");
    assert!(message.contains("stopped answering"), "'{message}'");
    assert!(
        message.contains("2 s"),
        "message does not give the deadline: '{message}'"
    );
    eprintln!("summary message: {message}");
    assert!(!running(fluid), "the stopped fluid-proc was not killed");
    assert!(
        proc_stat(fluid).is_none(),
        "the stopped fluid-proc was not reaped"
    );
    assert!(!running(structure), "struct-proc still runs");
    assert_no_ipc_files(&c);
}

#[test]
fn participants_exit_after_the_coupler_is_killed_and_leave_no_shared_memory() {
    let _dog = Watchdog::new("coupler-killed", Duration::from_secs(60));
    become_subreaper();
    let s = Scratch::new("coupler-killed");
    let (mut c, fluid, structure) = start_mid_run(&s, "coupler-killed", &[]);
    signal(c.pid, libc::SIGKILL);
    assert!(c.wait_exit(GONE).is_some());
    let t0 = Instant::now();
    for (pid, name) in [(fluid, "fluid-proc"), (structure, "struct-proc")] {
        let status = wait_orphan(pid, GONE)
            .unwrap_or_else(|| panic!("{name} still runs {GONE:?} after its coupler was killed"));
        eprintln!(
            "{name} exited {:?} after the coupler was killed (status {status:#x})",
            t0.elapsed()
        );
        assert!(
            libc::WIFEXITED(status) && libc::WEXITSTATUS(status) != 0,
            "{name} should exit with an error code, wait status {status:#x}"
        );
    }
    // The last participant out removes the run's files (the coupler cannot any more).
    let left = c.ipc_leftovers();
    assert!(
        left.is_empty(),
        "left behind after the coupler's death: {left:?}"
    );
}

#[test]
fn ctrl_c_stops_the_run_cleanly_and_says_where() {
    let _dog = Watchdog::new("ctrl-c", Duration::from_secs(60));
    let s = Scratch::new("ctrl-c");
    let (mut c, fluid, structure) = start_mid_run(&s, "ctrl-c", &[]);
    signal(c.pid, libc::SIGINT);
    let t0 = Instant::now();
    let status = c
        .wait_exit(GONE)
        .unwrap_or_else(|| panic!("coupler still runs {GONE:?} after Ctrl-C"));
    eprintln!(
        "Ctrl-C: coupler exited after {:?} with {status}",
        t0.elapsed()
    );
    assert_eq!(
        status.code(),
        Some(1),
        "documented exit code of an interrupted run is 1"
    );
    let sum = read_summary(&s.path("out"));
    let message = sum["message"].as_str().unwrap();
    assert_eq!(sum["status"], "failed", "{sum}");
    let step = sum["steps"].as_u64().unwrap();
    assert_eq!(message, format!("interrupted by a signal at step {step}"));
    // history.csv has every row up to the step it stopped at (one per 10 steps).
    let rows = fsi_tests::real::history_lines(&s.path("out"));
    let steps: Vec<u64> = rows[1..]
        .iter()
        .map(|r| r.split(',').next().unwrap().parse::<f64>().unwrap() as u64)
        .collect();
    let expected: Vec<u64> = (0..=step / 10).map(|k| 10 * k).collect();
    assert_eq!(
        steps, expected,
        "history.csv rows of an interrupted run at step {step}"
    );
    for r in &rows[1..] {
        assert_eq!(
            r.split(',').count(),
            rows[0].split(',').count(),
            "torn row '{r}'"
        );
    }
    assert!(
        !running(fluid) && !running(structure),
        "participants still run"
    );
    assert_no_ipc_files(&c);
}

/// `coupler run --out DIR` where DIR cannot be made or written: a clear error before any
/// participant starts, non-zero exit, no hang.
#[test]
fn an_unwritable_output_folder_is_refused_before_the_run() {
    let _dog = Watchdog::new("unwritable", Duration::from_secs(60));
    let s = Scratch::new("unwritable");
    let file = s.path("a-file");
    std::fs::write(&file, b"not a folder").unwrap();
    let under_file = file.join("out");
    let cases: Vec<(String, String)> = vec![
        (
            under_file.display().to_string(),
            format!(
                "cannot create the output folder {}: Not a directory (os error 20)",
                under_file.display()
            ),
        ),
        (
            file.display().to_string(),
            format!(
                "cannot create the output folder {}: File exists (os error 17)",
                file.display()
            ),
        ),
        (
            "/proc/fsi-out".to_string(),
            "cannot create the output folder /proc/fsi-out: No such file or directory (os error 2)"
                .to_string(),
        ),
        (
            "/proc/self".to_string(),
            "the output folder /proc/self is not writable".to_string(),
        ),
    ];
    for (i, (out, expected)) in cases.iter().enumerate() {
        let t0 = Instant::now();
        let mut c = CouplerProc::spawn(
            &["run", "--out", out, "--steps", "10", "--no-visual"],
            &s.dir,
            &format!("case{i}"),
        );
        let status = c
            .wait_exit(Duration::from_secs(20))
            .unwrap_or_else(|| panic!("coupler hangs with --out {out}"));
        let (stdout, stderr) = (c.stdout(), c.stderr());
        eprintln!(
            "--out {out}: {status} after {:?}\n{stdout}{stderr}",
            t0.elapsed()
        );
        assert!(!status.success(), "--out {out} accepted");
        assert!(
            stdout.contains(&format!("status       failed: {expected}")),
            "--out {out}: expected '{expected}' in\n{stdout}"
        );
        assert!(c.seen().is_empty(), "participants started: {:?}", c.seen());
        assert_no_ipc_files(&c);
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
}
