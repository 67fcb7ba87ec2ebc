//! End-to-end runs of the real `coupler` with its two participant processes.
//!
//! - The three-process run and the `--in-process` run of the same scene agree bit for bit
//!   (final state fingerprint, audit figures and every row of history.csv): the strongest test
//!   that the exchange loses nothing.
//! - A run leaves every output docs/outputs.md lists, and nothing in shared memory.

use fsi_tests::binaries::{scratch_dir, shm_entries, workspace_binary};
use fsi_tests::harness::Watchdog;
use fsi_tests::real::with_lines;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn run_coupler(args: &[&str]) -> std::process::Output {
    Command::new(workspace_binary("coupler"))
        .args(args)
        .output()
        .expect("start coupler")
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("valid JSON")
}

/// The default (paper) scene as `coupler scene` prints it.
fn paper_scene() -> String {
    shipped_scene("paper")
}

/// Shipped scene `name` as `coupler scene NAME` prints it.
fn shipped_scene(name: &str) -> String {
    let out = run_coupler(&["scene", name]);
    assert!(out.status.success());
    String::from_utf8(out.stdout).unwrap()
}

/// Writes scene `text` as `d/name.toml` and runs it for `steps` steps (the scene's for "") with
/// no visual output into `d/name`, with the `extra` flags: the coupler's output and the run's
/// summary.
fn run_variant(
    d: &Path,
    name: &str,
    text: &str,
    steps: &str,
    extra: &[&str],
) -> (std::process::Output, serde_json::Value) {
    let scene = d.join(format!("{name}.toml"));
    std::fs::write(&scene, text).unwrap();
    let dir = d.join(name);
    let mut args = vec!["run", scene.to_str().unwrap()];
    if !steps.is_empty() {
        args.extend(["--steps", steps]);
    }
    args.extend(["--no-visual", "--out", dir.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let out = run_coupler(&args);
    (out, summary(&dir))
}

/// All the gas mass is still inside the closed gas domain (particle masses are constant, so
/// where the particles are is what can change): the two sums have the same bits.
fn assert_gas_in_domain(s: &serde_json::Value) {
    let m0 = s["gas_mass_initial"].as_f64().unwrap();
    assert!(m0 > 0.0, "{s}");
    assert_eq!(
        s["gas_mass_in_domain"].as_f64(),
        Some(m0),
        "gas left the domain: {s}"
    );
}

/// As [`run_variant`], for a run that must be sound: it succeeds with status ok, loses no
/// particle and no gas out of the domain, and keeps its energy to 1 %; its summary.
fn run_sound(d: &Path, name: &str, text: &str, steps: &str, extra: &[&str]) -> serde_json::Value {
    let (out, a) = run_variant(d, name, text, steps, extra);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(a["status"], "ok", "{a}");
    assert_eq!(a["leaked_particles"], 0, "{a}");
    assert_gas_in_domain(&a);
    assert!(a["energy_drift"].as_f64().unwrap().abs() < 1e-2, "{a}");
    a
}

#[test]
fn three_processes_equal_in_process_bit_for_bit() {
    let _w = Watchdog::new(
        "three_processes_equal_in_process_bit_for_bit",
        Duration::from_secs(120),
    );
    let d = scratch_dir("bit-identity");
    let (a, b) = (d.join("processes"), d.join("in-process"));
    // Spawned to know its pid: its runs' shared memory carries it (`fsi_<pid>_…`), which keeps
    // the check below clear of the files of runs other tests have open meanwhile.
    let child = Command::new(workspace_binary("coupler"))
        .args(["run", "--steps", "150", "--no-visual", "--out"])
        .arg(&a)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start coupler");
    let pid = child.id();
    let out = child.wait_with_output().expect("coupler ends");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = run_coupler(&[
        "run",
        "--steps",
        "150",
        "--no-visual",
        "--in-process",
        "--out",
        b.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (sa, sb) = (summary(&a), summary(&b));
    assert_eq!(sa["mode"], "processes");
    assert_eq!(sb["mode"], "in-process");
    // In one process the participants advance one after the other: their compute times add
    // up to no more than the loop's.
    let t = &sb["timing"];
    let f = |k: &str| t[k].as_f64().unwrap_or_else(|| panic!("timing.{k}"));
    assert!(
        f("fluid_seconds") + f("structure_seconds") <= f("loop_seconds"),
        "in-process compute times overlap: {t}"
    );
    for key in [
        "state_hash",
        "mass_final",
        "energy_final",
        "mean_pressure_final",
        "max_penetration",
        "leaked_particles",
        "steps",
    ] {
        assert_eq!(sa[key], sb[key], "{key} differs between the two modes");
    }
    let ha = std::fs::read_to_string(a.join("history.csv")).unwrap();
    let hb = std::fs::read_to_string(b.join("history.csv")).unwrap();
    assert!(ha.lines().count() > 10);
    assert_eq!(ha, hb, "history.csv differs between the two modes");
    let left = shm_entries(&format!("fsi_{pid:x}_"));
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
}

#[test]
fn a_run_writes_every_promised_output() {
    let _w = Watchdog::new(
        "a_run_writes_every_promised_output",
        Duration::from_secs(120),
    );
    let d = scratch_dir("outputs").join("run");
    let out = run_coupler(&["run", "--steps", "60", "--out", d.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&d);
    for key in [
        "status",
        "message",
        "steps",
        "dt",
        "t_end",
        "wall_seconds",
        "timing",
        "fluid_particles",
        "wall_particles",
        "structure_nodes",
        "structure_elements",
        "mass_initial",
        "mass_final",
        "energy_initial",
        "energy_final",
        "leaked_particles",
        "max_penetration",
        "mean_pressure_final",
        "p_adiabatic",
        "p_isothermal",
    ] {
        assert!(!s[key].is_null(), "summary.json lacks '{key}'");
    }
    for key in [
        "fluid_seconds",
        "structure_seconds",
        "contact_seconds",
        "exchange_seconds",
    ] {
        assert!(s["timing"][key].as_f64().is_some(), "timing lacks '{key}'");
    }
    assert_eq!(s["status"], "ok");
    assert_eq!(s["steps"], 60);
    assert_eq!(s["fluid_particles"], 216);
    // The paper's step needs one fluid sub-step and is never taken again.
    assert_eq!(
        (
            s["fluid_substeps_max"].as_u64(),
            s["fluid_retried_steps"].as_u64()
        ),
        (Some(1), Some(0))
    );
    assert_gas_in_domain(&s);
    // The closed-form estimates of the scene (docs/physics.md, "The reference scene"): about 40 and 52 kPa.
    let pa = s["p_adiabatic"].as_f64().unwrap();
    let pi = s["p_isothermal"].as_f64().unwrap();
    assert!(
        (pa - 40.2e3).abs() < 1.0e3 && (pi - 52.2e3).abs() < 1.0e3,
        "{pa} {pi}"
    );

    let history = std::fs::read_to_string(d.join("history.csv")).unwrap();
    let header = history.lines().next().unwrap();
    for col in [
        "time",
        "pressure_mean",
        "number_density_mean",
        "total_energy",
        "gas_mass",
        "contacts",
        "tracked_pressure",
        "tracked_number_density",
        "fluid_substeps",
        "fluid_retried_steps",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "history.csv lacks column {col}"
        );
    }
    // history_every = 10 in the paper scene: steps 0, 10, …, 60.
    assert_eq!(history.lines().count(), 1 + 7);
    for f in [
        "particles.pvd",
        "membrane.pvd",
        "vtk/particles_000000.vtp",
        "vtk/particles_000060.vtp",
        "vtk/membrane_000060.vtu",
        "vtk/walls.vtp",
    ] {
        assert!(d.join(f).is_file(), "missing {f}");
    }
    for f in [
        "tracked_pressure.png",
        "tracked_number_density.png",
        "mean_pressure.png",
        "energy.png",
    ] {
        let p = d.join("plots").join(f);
        let bytes = std::fs::read(&p).unwrap_or_else(|_| panic!("missing plots/{f}"));
        assert_eq!(&bytes[1..4], b"PNG", "plots/{f} is not a PNG");
    }
}

/// The paper's contact model (`contact.model = "paper"`: its signed penalty, no collision
/// response) with a penalty a thousand times too soft (7 N/m) lets gas through the film: after
/// 150 steps the total mass is unchanged, as it always is (particle masses are constant), but
/// the gas mass inside the closed domain is smaller by the leaked particles' mass.
#[test]
fn gas_that_leaves_the_domain_is_missing_from_its_mass() {
    let _w = Watchdog::new(
        "gas_that_leaves_the_domain_is_missing_from_its_mass",
        Duration::from_secs(120),
    );
    let d = scratch_dir("soft-penalty");
    let soft = "name = \"soft\"\n[contact]\nmodel = \"paper\"\npenalty = 7.0\noffset = 0.0\n";
    let (out, s) = run_variant(&d, "soft", soft, "150", &["--in-process"]);
    assert!(out.status.success(), "{s}");
    assert_eq!(s["status"], "ok", "{s}");
    let leaked = s["leaked_particles"].as_u64().unwrap();
    assert!(leaked > 0, "{s}");
    assert_eq!(s["mass_initial"], s["mass_final"], "{s}");
    let (m0, m) = (
        s["gas_mass_initial"].as_f64().unwrap(),
        s["gas_mass_in_domain"].as_f64().unwrap(),
    );
    // Equal particle masses in the paper's tank: m0 / 216 each.
    let lost = (m0 - m) / (m0 / 216.0);
    assert!(
        (lost - leaked as f64).abs() < 1e-6,
        "{leaked} leaked but the domain lost {lost} particles' mass: {s}"
    );
}

/// The tube at a thousandth of the tank's pressure (the shipped `tube-gas` scene at 100 Pa):
/// the tank's gas runs ahead into the light gas far past what its fixed-h kernel resolves; the
/// multiphase volume cap bounds the volume a light particle counts with, and the run is sound
/// and the same bits as processes and in-process. Uncapped, the plan notes it.
#[test]
fn a_thousandfold_lighter_tube_gas_runs_with_the_volume_cap() {
    let _w = Watchdog::new(
        "a_thousandfold_lighter_tube_gas_runs_with_the_volume_cap",
        Duration::from_secs(180),
    );
    let d = scratch_dir("tube-gas-1000");
    // The shipped scene as it is (its volume cap included), the tube at 100 Pa.
    let capped = with_lines(
        &shipped_scene("tube-gas"),
        &[("gas_pressure", "gas_pressure = 100.0")],
    );
    assert!(capped.contains("\nvolume_cap = 1.75 "), "{capped}");
    let a = run_sound(&d, "capped", &capped, "300", &[]);
    let plan = a["plan"].to_string();
    assert!(plan.contains("multiphase volume cap"), "{plan}");
    assert!(plan.contains("0 start above it"), "{plan}");
    assert!(a["energy_drift"].as_f64().unwrap().abs() < 1e-2, "{a}");
    let (_, c) = run_variant(&d, "capped-in-process", &capped, "300", &["--in-process"]);
    assert!(a["state_hash"].is_string(), "{a}");
    assert_eq!(a["state_hash"], c["state_hash"], "the two modes differ");
    let without = with_lines(&capped, &[("volume_cap", "volume_cap = inf")]);
    let file = d.join("uncapped.toml");
    std::fs::write(&file, &without).unwrap();
    let out = run_coupler(&["run", "--check", file.to_str().unwrap()]);
    let check = String::from_utf8_lossy(&out.stdout);
    assert!(
        check.contains("note: tank : tube pressure 1000:1 with the multiphase sums uncapped")
            && !check.contains("multiphase volume cap"),
        "{check}"
    );
}

/// Gas in the tube at a tenth of the tank's pressure (`tube.gas_pressure`): with the
/// multiphase formulation the run is sound and the same bits as processes and in-process;
/// the paper's standard formulation (its densities of light particles beside heavy ones too
/// large, held by the continuity floor) runs too, and the plan notes what it weighs wrong.
#[test]
fn gas_in_the_tube_runs_with_either_formulation() {
    let _w = Watchdog::new(
        "gas_in_the_tube_runs_with_either_formulation",
        Duration::from_secs(180),
    );
    let d = scratch_dir("tube-gas");
    let paper = paper_scene();
    let with = |formulation: &str| {
        with_lines(
            &paper,
            &[
                ("gas_pressure", "gas_pressure = 1.0e4"),
                ("formulation", formulation),
            ],
        )
    };
    let run = |name: &str, text: &str, extra: &[&str]| run_variant(&d, name, text, "300", extra);
    let multiphase = with("formulation = \"multiphase\"");
    let (out, a) = run("multiphase", &multiphase, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(a["status"], "ok", "{a}");
    assert_eq!(a["fluid_particles"], 360);
    assert_eq!(a["leaked_particles"], 0);
    assert_gas_in_domain(&a);
    assert!(a["energy_drift"].as_f64().unwrap().abs() < 1e-2, "{a}");
    let plan = a["plan"].to_string();
    assert!(plan.contains("gas in the tube: 144 particles"), "{plan}");
    assert!(plan.contains("multiphase formulation"), "{plan}");
    let (out, b) = run("multiphase-in-process", &multiphase, &["--in-process"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for key in [
        "state_hash",
        "energy_final",
        "max_penetration",
        "mean_pressure_final",
    ] {
        assert_eq!(a[key], b[key], "{key} differs between the two modes");
    }

    let (_, s) = run("standard", &with("formulation = \"standard\""), &[]);
    assert_eq!(s["status"], "ok", "{s}");
    assert_eq!(s["leaked_particles"], 0);
    assert!(s["energy_drift"].as_f64().unwrap().abs() < 1e-2, "{s}");
    assert!(
        s["plan"]
            .to_string()
            .contains("note: sph.formulation = \\\"standard\\\" weighs neighbours by mass"),
        "{}",
        s["plan"]
    );
}

/// A 15 µm film (the shipped `thin-film` scene): the jet folds and crumples it, and the
/// collision response keeps every particle inside (no particle ends a step behind the film, none
/// unresolved), the energy accounted (`coupler/tests/collision.rs` shows a particle crossing a
/// folded film without the response).
#[test]
fn a_thin_film_holds_its_gas() {
    let _w = Watchdog::new("a_thin_film_holds_its_gas", Duration::from_secs(180));
    let d = scratch_dir("thin-film");
    let thin = shipped_scene("thin-film");
    let held = run_sound(&d, "held", &thin, "800", &["--in-process"]);
    assert_eq!(held["steps"], 800);
    assert!(held["collisions"].as_u64().unwrap() > 0, "{held}");
    assert_eq!(held["unresolved_crossings"], 0, "{held}");
    assert!(
        held["energy_drift"].as_f64().unwrap().abs() < 1e-2,
        "{held}"
    );
}

/// Film self-contact (`film.self_contact`, derived from the mesh: half the film's clearance at
/// rest): the thin-film scene at 5 µm crumples at its end cap, the contact keeps its folds
/// apart (summary and history say how much), and the run gives the same bits as three
/// processes and in-process (the structure's diagnostics cross the wire).
#[test]
fn a_five_micron_film_runs_with_its_folds_kept_apart() {
    let _w = Watchdog::new(
        "a_five_micron_film_runs_with_its_folds_kept_apart",
        Duration::from_secs(180),
    );
    let d = scratch_dir("self-contact");
    let thin = with_lines(
        &shipped_scene("thin-film"),
        &[("thickness", "thickness = 5.0e-6")],
    );
    assert!(thin.contains("\nthickness = 5.0e-6\n"), "{thin}");
    let a = run_sound(&d, "folded", &thin, "800", &[]);
    let plan = a["plan"].to_string();
    assert!(plan.contains("film.self_contact"), "{plan}");
    let gap = a["plan"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|l| l.as_str())
        .find_map(|l| l.split("film.self_contact = ").nth(1))
        .and_then(|v| v.split(' ').next())
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no derived gap in {plan}"));
    assert!(a["self_contacts_max"].as_u64().unwrap() > 0, "{a}");
    let closest = a["self_contact_closest"].as_f64().unwrap();
    assert!(closest > 0.0 && closest < gap, "{a}");
    let history = std::fs::read_to_string(d.join("folded").join("history.csv")).unwrap();
    let header: Vec<&str> = history.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|c| *c == "self_contacts").unwrap();
    let most = history
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(k).unwrap().parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!(most > 0.0 && most <= a["self_contacts_max"].as_f64().unwrap());
    let (_, b) = run_variant(&d, "folded-in-process", &thin, "800", &["--in-process"]);
    assert!(a["state_hash"].is_string(), "{a}");
    assert_eq!(a["state_hash"], b["state_hash"], "the two modes differ");
    assert_eq!(a["self_contacts_max"], b["self_contacts_max"]);
}

/// 300 times the paper's tank pressure, only the physical input changed: the penalty derived
/// from the particle mass (300 times the paper's) keeps ω Δt where it is, and the run of
/// 0.25 ms is sound at the paper's step; the plan gives the derivations.
#[test]
fn three_hundred_times_the_pressure_runs_with_the_derived_numerics() {
    let _w = Watchdog::new(
        "three_hundred_times_the_pressure_runs_with_the_derived_numerics",
        Duration::from_secs(180),
    );
    let d = scratch_dir("high-pressure");
    let text = "name = \"p300\"\n[run]\nend_time = 2.5e-4\n[gas]\npressure = 3.0e7\n";
    let a = run_sound(&d, "p300", text, "", &["--in-process"]);
    assert_eq!(a["dt"], 1e-6, "{a}");
    assert_eq!(a["steps"], 250, "{a}");
    assert_eq!(a["unresolved_crossings"], 0, "{a}");
    assert!(a["energy_drift"].as_f64().unwrap().abs() < 1e-2, "{a}");
    let plan = a["plan"].to_string();
    for key in [
        "contact.penalty",
        "run.dt",
        "tube.segments_around",
        "film.self_contact",
    ] {
        assert!(plan.contains(key), "{key} not derived in the plan: {plan}");
    }
}
