//! Scene validation through the real `coupler` binary: typical mistakes give exit code 2 and
//! exactly the expected one-line message (file:line: key 'section.key': what is wrong and what
//! is allowed), before anything starts; the shipped scenes pass `coupler run --check`.

use fsi_tests::harness::Watchdog;
use fsi_tests::real::{CouplerProc, Scratch};
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(20);

/// (file name, scene source, expected stderr without the "coupler: " and the newline).
const MISTAKES: &[(&str, &str, &str)] = &[
    (
        "typo.toml",
        "name = \"x\"\n[gas]\npresure = 1e5\n",
        "typo.toml:3: key 'gas.presure': is not a known key here; allowed: pressure, temperature, kappa, gas_constant (did you mean 'pressure'?)",
    ),
    (
        "section.toml",
        "name = \"x\"\n[gaz]\npressure = 1e5\n",
        "section.toml:2: key 'gaz': is not a known key here; allowed: name, run, gas, tank, tube, film, sph, contact, structure (did you mean 'gas'?)",
    ),
    (
        "negative-pressure.toml",
        "name = \"x\"\n[gas]\npressure = -5.0\n",
        "negative-pressure.toml:3: key 'gas.pressure': value -5 is out of range; allowed > 0 and ≤ 1000000000 Pa",
    ),
    (
        "kappa.toml",
        "name = \"x\"\n\n[gas]\ntemperature = 300.0\nkappa = 1.0\n",
        "kappa.toml:5: key 'gas.kappa': value 1 is out of range; allowed > 1 and ≤ 3",
    ),
    (
        "kappa-below.toml",
        "name = \"x\"\n[gas]\nkappa = 0.9\n",
        "kappa-below.toml:3: key 'gas.kappa': value 0.9 is out of range; allowed > 1 and ≤ 3",
    ),
    (
        "string-for-number.toml",
        "name = \"x\"\n[gas]\npressure = \"high\"\n",
        "string-for-number.toml:3: key 'gas.pressure': expected a number, found string \"high\"",
    ),
    (
        "float-for-count.toml",
        "name = \"x\"\n[tank]\nparticles_per_edge = 6.5\n",
        "float-for-count.toml:3: key 'tank.particles_per_edge': expected a whole number from 0 to 4294967295, found floating point `6.5`",
    ),
    (
        "negative-steps.toml",
        "name = \"x\"\n[run]\nsteps = -5\n",
        "negative-steps.toml:3: key 'run.steps': expected a whole number ≥ 0, found integer `-5`",
    ),
    (
        "nan.toml",
        "name = \"x\"\n[run]\ndt = nan\n",
        "nan.toml:3: key 'run.dt': value NaN is out of range; allowed > 0 and ≤ 1 s",
    ),
    (
        "malformed.toml",
        "name = \"x\"\n[gas\npressure = 1.0\n",
        "malformed.toml:2: key 'gas': unclosed table, expected `]`",
    ),
    (
        "no-name.toml",
        "[gas]\npressure = 1e5\n",
        "no-name.toml: key 'name': is required",
    ),
    (
        "tube-radius.toml",
        "name = \"x\"\n[tank]\noutlet_radius = 0.010\n[tube]\nradius = 0.012\n",
        "tube-radius.toml:5: key 'tube.radius': 0.012 m must equal tank.outlet_radius = 0.01 m (the tube is glued over the outlet)",
    ),
    (
        "variable-continuity.toml",
        "name = \"x\"\n[sph]\nsmoothing = \"variable\"\n",
        "variable-continuity.toml:3: key 'sph.density': 'continuity' does not work with smoothing = \"variable\"; it needs density = \"summation\" (h follows ρ through the summation)",
    ),
    (
        "variable-continuity-explicit.toml",
        "name = \"x\"\n[sph]\nsmoothing = \"variable\"\ndensity = \"continuity\"\n",
        "variable-continuity-explicit.toml:4: key 'sph.density': 'continuity' does not work with smoothing = \"variable\"; it needs density = \"summation\" (h follows ρ through the summation)",
    ),
    (
        "kernel.toml",
        "name = \"x\"\n[sph]\nkernel = \"gaussian\"\n",
        "kernel.toml:3: key 'sph.kernel': 'gaussian' is not allowed; choose one of cubic-spline, wendland-c2",
    ),
];

#[test]
fn typical_mistakes_give_exit_code_2_and_the_exact_message() {
    let _dog = Watchdog::new("validation", Duration::from_secs(60));
    let s = Scratch::new("validation");
    let out = s.path("out");
    let mut wrong = Vec::new();
    for (name, src, expected) in MISTAKES {
        let path = s.path(name);
        std::fs::write(&path, src).unwrap();
        // Relative path as a user types it: the message names the file as given.
        let mut c = CouplerProc::spawn_in(
            &["run", name, "--out", out.to_str().unwrap()],
            &s.dir,
            &s.dir,
            name,
        );
        let status = c
            .wait_exit(LIMIT)
            .unwrap_or_else(|| panic!("{name}: coupler hangs"));
        let stderr = c.stderr();
        assert_eq!(status.code(), Some(2), "{name}: {status}\n{stderr}");
        assert!(c.seen().is_empty(), "{name}: participants started");
        let expected = format!("coupler: {expected}\n");
        if stderr != expected {
            wrong.push(format!(
                "{name}:\n  expected: {expected}  got:      {stderr}"
            ));
        }
    }
    assert!(wrong.is_empty(), "messages differ:\n{}", wrong.join("\n"));
    assert!(!out.exists(), "a refused scene created its output folder");
}

#[test]
fn shipped_scenes_pass_the_check() {
    let _dog = Watchdog::new("shipped-check", Duration::from_secs(60));
    let s = Scratch::new("shipped-check");
    for name in [
        "paper",
        "improved",
        "paper-inviscid",
        "free-expansion",
        "tube-gas",
        "thin-film",
        "high-pressure",
    ] {
        let (status, toml, stderr) =
            CouplerProc::run(&["scene", name], &s.dir, &format!("scene-{name}"), LIMIT);
        assert!(status.success(), "coupler scene {name}: {stderr}");
        let path = s.path(&format!("{name}.toml"));
        std::fs::write(&path, &toml).unwrap();
        let (status, stdout, stderr) = CouplerProc::run(
            &["run", path.to_str().unwrap(), "--check"],
            &s.dir,
            &format!("check-{name}"),
            LIMIT,
        );
        assert!(
            status.success(),
            "coupler run {name}.toml --check: {status}\n{stdout}\n{stderr}"
        );
        assert!(
            stdout.starts_with(&format!("scene '{name}' is valid\n")),
            "{stdout}"
        );
        // The tank line counts the tank's particles; the tube's gas has a line of its own.
        if name == "tube-gas" {
            assert!(stdout.contains(", 216 fluid + "), "{stdout}");
            assert!(
                stdout.contains("\ngas in the tube: 144 particles at 10000 Pa"),
                "{stdout}"
            );
        }
    }
    // Without a file: the built-in default scene.
    let (status, stdout, _) = CouplerProc::run(&["run", "--check"], &s.dir, "check-default", LIMIT);
    assert!(status.success());
    assert!(stdout.starts_with("scene 'paper' is valid\n"), "{stdout}");
    let (status, _, stderr) = CouplerProc::run(&["scene", "nosuch"], &s.dir, "scene-nosuch", LIMIT);
    assert_eq!(status.code(), Some(2));
    assert_eq!(
        stderr,
        "coupler: no shipped scene 'nosuch'; choose one of paper, improved, paper-inviscid, free-expansion, tube-gas, thin-film, high-pressure\n"
    );
    let missing = s.path("missing.toml");
    let (status, _, stderr) = CouplerProc::run(
        &["run", missing.to_str().unwrap()],
        &s.dir,
        "missing",
        LIMIT,
    );
    assert_eq!(status.code(), Some(2));
    assert_eq!(
        stderr,
        format!(
            "coupler: cannot read the scene file {}: No such file or directory (os error 2) (nor is it a shipped scene: paper, improved, paper-inviscid, free-expansion, tube-gas, thin-film, high-pressure)\n",
            missing.display()
        )
    );
    // Where no such file exists, a shipped scene's name runs that scene.
    let (status, stdout, stderr) =
        CouplerProc::run(&["run", "thin-film", "--check"], &s.dir, "by-name", LIMIT);
    assert!(status.success(), "{stderr}");
    assert!(stdout.starts_with("scene 'thin-film' is valid"), "{stdout}");
}

/// `coupler scene | head -c0` and `coupler run --check | head -c0`: the reader has closed the
/// pipe before the coupler writes; the coupler ends quietly (no panic message on stderr).
#[test]
fn a_closed_stdout_ends_the_printing_commands_quietly() {
    use std::process::{Command, Stdio};
    let _dog = Watchdog::new("closed-stdout", Duration::from_secs(60));
    for args in [&["scene", "paper"][..], &["run", "--check"][..]] {
        let mut child = Command::new(fsi_tests::real::program("coupler"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("coupler starts");
        // Closed long before the process has started up and written anything.
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("coupler ends");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.is_empty(),
            "coupler {args:?} with a closed stdout ({}): {stderr}",
            out.status
        );
    }
}
