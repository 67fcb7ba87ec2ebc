//! `coupler resume`: a run continued from its checkpoint ends bit for bit where the
//! uninterrupted run ends (summary.json state_hash, mass_final, energy_final; history.csv row
//! for row), through processes and in-process, also after the coupler was killed (-9) at a
//! random time, and with a step the scene derived (`run.dt`); resuming a folder without a
//! (valid) checkpoint is a clear error.

use fsi_tests::harness::Watchdog;
use fsi_tests::real::{
    become_subreaper, history_lines, read_summary, signal, wait_orphan, with_lines,
    write_test_scene, CouplerProc, Rng, Scratch,
};
use std::path::Path;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(40);

fn run_ok(args: &[&str], s: &Scratch, tag: &str) {
    let (status, stdout, stderr) = CouplerProc::run(args, &s.dir, tag, LIMIT);
    assert!(
        status.success(),
        "coupler {args:?}: {status}\n{stdout}\n{stderr}"
    );
}

/// The final state of a run as the bits of its summary (what must not change on resume).
fn final_state(dir: &Path) -> (String, u64, u64, u64, u64) {
    let s = read_summary(dir);
    assert_eq!(s["status"], "ok", "{s}");
    let bits = |k: &str| {
        s[k].as_f64()
            .unwrap_or_else(|| panic!("{k} in {s}"))
            .to_bits()
    };
    (
        s["state_hash"].as_str().unwrap().to_string(),
        s["steps"].as_u64().unwrap(),
        bits("mass_final"),
        bits("energy_final"),
        bits("mean_pressure_final"),
    )
}

fn assert_same_run(a: &Path, b: &Path) {
    assert_eq!(
        final_state(a),
        final_state(b),
        "final states of {} and {}",
        a.display(),
        b.display()
    );
    let (ha, hb) = (history_lines(a), history_lines(b));
    assert_eq!(ha.len(), hb.len(), "history.csv row counts");
    for (i, (ra, rb)) in ha.iter().zip(&hb).enumerate() {
        assert_eq!(ra, rb, "history.csv line {}", i + 1);
    }
}

/// Runs `coupler run <scene> --out <dir> --steps <steps> --checkpoint-every 100 --no-visual
/// mode…` to its end.
fn run_scene(s: &Scratch, scene: &str, dir: &str, steps: &str, mode: &[&str], tag: &str) {
    let mut args = vec![
        "run",
        scene,
        "--out",
        dir,
        "--steps",
        steps,
        "--checkpoint-every",
        "100",
        "--no-visual",
    ];
    args.extend_from_slice(mode);
    run_ok(&args, s, tag);
}

/// A: 300 steps straight; B: 200 steps (checkpoint at 100), then resumed to 300.
fn resumed_equals_uninterrupted(s: &Scratch, mode: &[&str]) {
    let scene = write_test_scene(&s.dir);
    let scene = scene.to_str().unwrap();
    let (a, b) = (s.path("A"), s.path("B"));
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let t0 = Instant::now();
    run_scene(s, scene, a, "300", mode, "A");
    run_scene(s, scene, b, "200", mode, "B");
    assert!(Path::new(b).join("checkpoint.bin").is_file());
    assert!(
        !Path::new(b).join(".checkpoint.bin.tmp").exists(),
        "temporary checkpoint left"
    );
    run_ok(&["resume", b, "--steps", "300"], s, "resume");
    eprintln!("{mode:?}: three runs took {:?}", t0.elapsed());
    assert_same_run(Path::new(a), Path::new(b));
    let mode_b = read_summary(Path::new(b))["mode"].clone();
    let expected = if mode.is_empty() {
        "processes"
    } else {
        "in-process"
    };
    assert_eq!(mode_b, expected, "resume kept the mode of the run");
}

/// `--checkpoint-every K` also checkpoints the last step, so a finished run can be extended:
/// 200 steps with K = 200 (no checkpoint but the last), then `coupler resume --steps 400`, ends
/// bit for bit where 400 uninterrupted steps end.
#[test]
fn a_finished_run_is_extended_bit_identically() {
    let _dog = Watchdog::new("resume-extend", Duration::from_secs(150));
    let s = Scratch::new("resume-extend");
    let scene = write_test_scene(&s.dir);
    let scene = scene.to_str().unwrap();
    let (a, b) = (s.path("A"), s.path("B"));
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let common = ["--no-visual", "--in-process"];
    run_ok(
        &[
            &["run", scene, "--out", a, "--steps", "400"][..],
            &common[..],
        ]
        .concat(),
        &s,
        "A",
    );
    run_ok(
        &[
            &[
                "run",
                scene,
                "--out",
                b,
                "--steps",
                "200",
                "--checkpoint-every",
                "200",
            ][..],
            &common[..],
        ]
        .concat(),
        &s,
        "B",
    );
    assert!(
        Path::new(b).join("checkpoint.bin").is_file(),
        "no checkpoint at the last step of a finished run"
    );
    run_ok(&["resume", b, "--steps", "400"], &s, "extend");
    assert_same_run(Path::new(a), Path::new(b));
}

#[test]
fn resumed_run_in_process_is_bit_identical() {
    let _dog = Watchdog::new("resume-in-process", Duration::from_secs(150));
    let s = Scratch::new("resume-in-process");
    resumed_equals_uninterrupted(&s, &["--in-process"]);
}

/// Through processes: resumed after a clean end at step 200, and after the coupler was killed
/// (-9) at a random time after its first checkpoint (what the folder holds must resume to
/// exactly the uninterrupted result: nothing lost, nothing torn).
#[test]
fn resumed_run_through_processes_is_bit_identical_also_after_a_kill() {
    let _dog = Watchdog::new("resume-processes", Duration::from_secs(150));
    become_subreaper();
    let s = Scratch::new("resume-processes");
    resumed_equals_uninterrupted(&s, &[]);

    let scene = s.path("reliability.toml");
    let c_dir = s.path("C");
    let (scene, c) = (scene.to_str().unwrap(), c_dir.to_str().unwrap());
    let args = [
        "run",
        scene,
        "--out",
        c,
        "--steps",
        "300",
        "--checkpoint-every",
        "100",
        "--no-visual",
    ];
    let mut proc_c = CouplerProc::spawn(&args, &s.dir, "C");
    let cp = c_dir.join("checkpoint.bin");
    let t0 = Instant::now();
    while !cp.exists() {
        assert!(!proc_c.exited(), "run C ended early: {}", proc_c.stderr());
        assert!(t0.elapsed() < LIMIT, "no checkpoint after {LIMIT:?}");
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut rng = Rng::from_env_or_clock("resume-after-kill");
    std::thread::sleep(Duration::from_millis(rng.range(0, 500)));
    let finished = proc_c.exited();
    signal(proc_c.pid, libc::SIGKILL);
    proc_c
        .wait_exit(Duration::from_secs(5))
        .expect("killed coupler reaped");
    for (pid, _) in proc_c.seen().to_vec() {
        wait_orphan(pid, Duration::from_secs(20))
            .expect("participant exits after its coupler died");
    }
    let left = proc_c.ipc_leftovers();
    assert!(
        left.is_empty(),
        "files left after the coupler's death: {left:?}"
    );
    let rows = history_lines(&c_dir).len() - 1;
    eprintln!("killed run C with {rows} history rows (finished before the kill: {finished})");
    if c_dir.join("summary.json").exists() {
        // The kill came after the run's end (summary.json is written last, atomically): the
        // result is already there.
        assert_eq!(read_summary(&c_dir)["status"], "ok");
    } else {
        run_ok(&["resume", c, "--steps", "300"], &s, "resume-C");
    }
    assert_same_run(&s.path("A"), &c_dir);
}

#[test]
fn resume_without_a_valid_checkpoint_is_a_clear_error() {
    let _dog = Watchdog::new("resume-errors", Duration::from_secs(60));
    let s = Scratch::new("resume-errors");
    let resume = |dir: &Path, steps: &str, tag: &str| {
        let d = dir.to_str().unwrap();
        let (status, stdout, stderr) = CouplerProc::run(
            &["resume", d, "--steps", steps],
            &s.dir,
            tag,
            Duration::from_secs(20),
        );
        assert_eq!(
            status.code(),
            Some(2),
            "{tag}: {status}\n{stdout}\n{stderr}"
        );
        assert!(stdout.is_empty(), "{tag}: {stdout}");
        stderr
    };
    let empty = s.path("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_eq!(
        resume(&empty, "100", "empty"),
        format!(
            "coupler: {}/checkpoint.bin: no checkpoint to resume from (No such file or directory (os error 2)); run with --checkpoint-every K first\n",
            empty.display()
        )
    );
    let missing = s.path("no-such-folder");
    assert_eq!(
        resume(&missing, "100", "missing"),
        format!(
            "coupler: {}/checkpoint.bin: no checkpoint to resume from (No such file or directory (os error 2)); run with --checkpoint-every K first\n",
            missing.display()
        )
    );
    assert!(
        !missing.exists(),
        "resume created the folder it could not resume"
    );

    // A real checkpoint, then damaged copies of it.
    let run = s.path("run");
    run_ok(
        &[
            "run",
            write_test_scene(&s.dir).to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
            "--steps",
            "50",
            "--checkpoint-every",
            "50",
            "--no-visual",
            "--in-process",
        ],
        &s,
        "run",
    );
    let bytes = std::fs::read(run.join("checkpoint.bin")).unwrap();
    assert_eq!(
        resume(&run, "50", "too-few"),
        "coupler: the checkpoint is at step 50; --steps must be larger\n"
    );
    let cut = s.path("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::write(cut.join("checkpoint.bin"), &bytes[..bytes.len() / 2]).unwrap();
    let e = resume(&cut, "100", "cut");
    let expected = format!(
        "coupler: {}/checkpoint.bin: damaged checkpoint: cannot decode message",
        cut.display()
    );
    assert!(
        e.starts_with(&expected),
        "'{e}' should start with '{expected}'"
    );
    let empty_file = s.path("zero");
    std::fs::create_dir_all(&empty_file).unwrap();
    std::fs::write(empty_file.join("checkpoint.bin"), b"").unwrap();
    let e = resume(&empty_file, "100", "zero");
    assert!(e.contains("damaged checkpoint"), "{e}");

    // A sound checkpoint whose fluid part is damaged (or of another fluid-proc's format): the
    // run fails at the restore, and summary.json names the participant and the checkpoint's step.
    let mut cp = coupler::run::read_checkpoint(&run).unwrap();
    cp.fluid.truncate(cp.fluid.len() / 2);
    let bad = s.path("bad-fluid");
    std::fs::create_dir_all(&bad).unwrap();
    std::fs::write(
        bad.join("checkpoint.bin"),
        protocol::codec::encode(&cp).unwrap(),
    )
    .unwrap();
    let (status, stdout, stderr) = CouplerProc::run(
        &["resume", bad.to_str().unwrap(), "--steps", "100"],
        &s.dir,
        "bad-fluid",
        Duration::from_secs(20),
    );
    assert_eq!(status.code(), Some(1), "{status}\n{stdout}\n{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(bad.join("summary.json")).unwrap()).unwrap();
    let message = summary["message"].as_str().unwrap_or_default();
    assert_eq!(summary["status"], "failed", "{summary}");
    assert!(
        message.starts_with("fluid participant")
            && message.contains("at step 50: fluid checkpoint"),
        "{message}"
    );
}

/// The collision response remembers where every particle was at the end of the previous step
/// (its test is continuous in time over the step); that memory is in the checkpoint. A 15 µm
/// film, checkpointed at step 493 while particles collide with it, and resumed: the run ends
/// bit for bit where the uninterrupted one does.
#[test]
fn a_resumed_run_keeps_the_collision_response_state() {
    let _dog = Watchdog::new("resume-held", Duration::from_secs(150));
    let s = Scratch::new("resume-held");
    let (status, paper, stderr) = CouplerProc::run(&["scene", "paper"], &s.dir, "scene", LIMIT);
    assert!(status.success(), "{stderr}");
    let text = with_lines(
        &paper,
        &[
            ("thickness", "thickness = 15.0e-6"),
            ("history_every", "history_every = 1"),
        ],
    );
    let scene = s.path("thin.toml");
    std::fs::write(&scene, text).unwrap();
    let scene = scene.to_str().unwrap();
    let (a, b) = (s.path("A"), s.path("B"));
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let run = |out: &str, steps: &str, tag: &str| {
        let args = [
            "run",
            scene,
            "--out",
            out,
            "--steps",
            steps,
            "--checkpoint-every",
            "493",
            "--in-process",
            "--no-visual",
        ];
        run_ok(&args, &s, tag);
    };
    run(a, "700", "A");
    run(b, "493", "B");
    run_ok(&["resume", b, "--steps", "700"], &s, "resume");
    assert_same_run(Path::new(a), Path::new(b));
    let lines = history_lines(Path::new(a));
    let col = lines[0]
        .split(',')
        .position(|c| c == "collisions")
        .expect("history.csv has collisions");
    let around: f64 = lines
        .iter()
        .skip(480)
        .take(30)
        .filter_map(|l| l.split(',').nth(col)?.parse::<f64>().ok())
        .sum();
    assert!(around > 0.0, "no collision near the checkpoint");
    let (sa, sb) = (read_summary(Path::new(a)), read_summary(Path::new(b)));
    assert_eq!(sa["collisions"], sb["collisions"]);
    assert_eq!(sb["unresolved_crossings"], 0);
}

/// A helium tank: its escape speed makes the derived coupling step shorter than 1 µs, and the
/// run resumes to the same bits (the checkpoint's copy of the scene gives the same step and
/// the same derived penalty).
#[test]
fn a_resumed_run_keeps_the_step_its_scene_resolved() {
    let _dog = Watchdog::new("resume-dt-scale", Duration::from_secs(120));
    let s = Scratch::new("resume-dt-scale");
    let (a, b) = (s.path("A"), s.path("B"));
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let mode = ["--in-process"];
    let scene = s.path("helium.toml");
    std::fs::write(
        &scene,
        "name = \"helium\"\n[gas]\nkappa = 1.667\ngas_constant = 2077.0\n",
    )
    .unwrap();
    let scene = scene.to_str().unwrap();
    run_scene(&s, scene, a, "300", &mode, "A");
    run_scene(&s, scene, b, "200", &mode, "B");
    run_ok(&["resume", b, "--steps", "300"], &s, "resume");
    assert_same_run(Path::new(a), Path::new(b));
    let dt = read_summary(Path::new(b))["dt"].as_f64().unwrap();
    // 0.5 × min(dx, radius) / (2 c₀/(κ − 1)) for helium at 293.15 K in the paper's tank.
    let c0 = (1.667f64 * 2077.0 * 293.15).sqrt();
    let dx = (19.7e-6f64).cbrt() / 6.0;
    let expected = 0.5 * dx / (2.0 * c0 / 0.667);
    assert!(
        (dt - expected).abs() < 1e-12 * expected,
        "the derived step {dt} ≠ {expected}"
    );
}
