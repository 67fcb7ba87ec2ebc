//! `coupler riemann`: its argument checks (states that generate a vacuum, malformed states,
//! domains too short for the walls), its outputs (riemann.csv, riemann.png, riemann.json,
//! exact.csv), and docs/gas-scheme.md naming the library's default gas scheme.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("coupler-riemann-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn riemann(args: &[&str], out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_coupler"))
        .arg("riemann")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("coupler runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn vacuum_generating_states_are_refused_with_the_reason() {
    let d = tmp("vacuum");
    // c = √(1.4·0.4/1): the critical separation speed is 2(2c)/(γ − 1) = 7.48.
    let o = riemann(&["--left", "1,-4,0.4", "--right", "1,4,0.4"], &d);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("vacuum") && err.contains("7.48"), "{err}");
    assert!(!d.join("riemann.csv").exists());
    // Just below the critical speed it runs (Toro's 123 problem is close to it too).
    let o = riemann(
        &[
            "--left",
            "1,-3,0.4",
            "--right",
            "1,3,0.4",
            "--particles",
            "200",
        ],
        &d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
}

#[test]
fn malformed_and_unphysical_states_are_refused_naming_the_flag() {
    let d = tmp("bad");
    for (args, needle) in [
        (vec!["--left", "1,2"], "--left"),
        (vec!["--left", "1,x,1"], "'x' is not a finite number"),
        (vec!["--right", "1,0,1,4"], "ρ,u,p"),
        (
            vec!["--left", "1,0,-1", "--right", "1,0,1"],
            "left pressure",
        ),
        (vec!["--left", "0,0,1", "--right", "1,0,1"], "left density"),
        (vec!["--left", "1,0,1"], "--right are both needed"),
        (vec!["sod", "--gamma", "1"], "gamma"),
        (vec!["sod", "--domain", "0.1,0.5"], "diaphragm"),
        (vec!["sod", "--particles", "3"], "--particles"),
        (vec!["nosuch"], "no preset 'nosuch'"),
        (vec!["sod", "--scheme", "magic"], "--scheme magic"),
    ] {
        let o = riemann(&args, &d);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn a_domain_too_short_for_the_walls_is_run_and_said_so() {
    let d = tmp("short");
    // Sod's shock is at 0.26 by t = 0.15: a wall at 0.2 meets it.
    let o = riemann(&["sod", "--domain", "-0.5,0.2", "--particles", "300"], &d);
    let out = text(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(out.contains("too short on the right"), "{out}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("riemann.json")).unwrap()).unwrap();
    assert_eq!(j["warnings"].as_array().map(|a| a.len()), Some(1), "{j}");
    // The default domain of a moving state keeps the wall's own wave out: Lax's left gas moves
    // away from its wall at 0.698, the rarefaction it starts runs at u + c = 4.03.
    let o = riemann(&["lax", "--particles", "300"], &d);
    let out = text(&o.stdout);
    assert!(!out.contains("warning"), "{out}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("riemann.json")).unwrap()).unwrap();
    let a = j["problem"]["domain"][0].as_f64().unwrap();
    assert!(a < -0.5 - 4.03 * 0.14, "{a}");
}

#[test]
fn sod_writes_the_particles_the_figure_and_the_errors() {
    let d = tmp("sod");
    let o = riemann(&["sod", "--particles", "180"], &d);
    let out = text(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(
        out.contains("L1 errors") && out.contains("160 + 20"),
        "{out}"
    );
    // riemann.csv: the contract's columns, one row per particle, ordered along x.
    let csv = std::fs::read_to_string(d.join("riemann.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x,rho,u,p,e,m,h"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 180);
    assert!(rows.windows(2).all(|w| w[0][0] <= w[1][0]));
    // Equal masses, p = (γ − 1) ρ e, and the L1 density error recomputed from the file
    // against the exact solution (|x| < 0.4) is the one reported.
    let m0 = rows[0][5];
    let ex = fluid::exact::riemann::Riemann::new(
        fluid::exact::riemann::Primitive {
            rho: 1.0,
            u: 0.0,
            p: 1.0,
        },
        fluid::exact::riemann::Primitive {
            rho: 0.125,
            u: 0.0,
            p: 0.1,
        },
        1.4,
    );
    let (mut num, mut den) = (0.0, 0.0);
    for r in &rows {
        assert!((r[5] - m0).abs() < 1e-12 * m0);
        assert!((r[3] - 0.4 * r[1] * r[4]).abs() < 1e-9 * r[3]);
        if r[0].abs() < 0.4 {
            let v = r[5] / r[1];
            num += v * (r[1] - ex.sample(r[0] / 0.15).rho).abs();
            den += v;
        }
    }
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("riemann.json")).unwrap()).unwrap();
    let e = j["errors"]["rho"].as_f64().unwrap();
    assert!((num / den - e).abs() < 1e-9 * e, "{} vs {e}", num / den);
    // A first-order error at this resolution (the 720-particle case is ≈ 2·10⁻³).
    assert!(e > 1e-3 && e < 1.5e-2, "{e}");
    assert_eq!(j["status"], "ok");
    // riemann.png: four panels of 800 × 520, not blank.
    let dec = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(d.join("riemann.png")).unwrap(),
    ));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1600, 1040));
    let dark = buf[..info.buffer_size()]
        .chunks(3)
        .filter(|p| p.iter().all(|&c| c < 128))
        .count();
    assert!(dark > 1000, "{dark} dark pixels");
    // exact.csv samples the exact solution over the domain.
    let exact = std::fs::read_to_string(d.join("exact.csv")).unwrap();
    assert!(exact.starts_with("x,rho,u,p,e\n") && exact.lines().count() > 1000);
}

/// docs/gas-scheme.md is the output of `coupler riemann --scan`; the setting it chose must be
/// the library's default.
#[test]
fn the_documented_choice_is_the_library_default() {
    let doc = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/gas-scheme.md"),
    )
    .expect("docs/gas-scheme.md");
    let line = doc
        .lines()
        .find(|l| l.starts_with("Chosen"))
        .expect("a Chosen line");
    let value = |key: &str| -> f64 {
        let at = line.find(&format!("{key} = ")).expect(key) + key.len() + 3;
        line[at..]
            .split([',', ';'])
            .next()
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    };
    let d = fluid::gas_scheme::GasParams::default();
    assert_eq!(
        (value("η"), value("α_u"), value("α_min"), value("decay")),
        (d.eta, d.conductivity, d.alpha_min, d.decay),
        "{line}"
    );
}
