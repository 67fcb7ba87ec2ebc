//! docs/outputs.md lists everything a run writes: a short run of the default scene (processes,
//! VTK frames and plots on), then every `summary.json` key (nested ones as `section` and
//! `key`), every `history.csv` column and every VTK data array of its files must appear on
//! the page as `` `name` ``.

use fsi_tests::harness::Watchdog;
use fsi_tests::real::{read_summary, CouplerProc, Scratch};
use std::collections::BTreeSet;
use std::path::Path;
use std::time::Duration;

fn documented() -> String {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/outputs.md");
    std::fs::read_to_string(path).expect("docs/outputs.md")
}

/// Names of the `<DataArray Name="…">` of a VTK XML file (the points' coordinates excepted).
fn vtk_arrays(path: &Path, out: &mut BTreeSet<String>) {
    let text = std::fs::read_to_string(path).unwrap();
    for part in text.split("<DataArray").skip(1) {
        let tag = part.split('>').next().unwrap_or("");
        if let Some(rest) = tag.split("Name=\"").nth(1) {
            let name = rest.split('"').next().unwrap_or("");
            out.insert(name.to_string());
        }
    }
}

#[test]
fn everything_a_run_writes_is_documented() {
    let _dog = Watchdog::new("outputs-doc", Duration::from_secs(120));
    let s = Scratch::new("outputs-doc");
    let out = s.path("run");
    let (status, stdout, stderr) = CouplerProc::run(
        &["run", "--steps", "20", "--out", out.to_str().unwrap()],
        &s.dir,
        "run",
        Duration::from_secs(90),
    );
    assert!(status.success(), "{status}\n{stdout}\n{stderr}");
    let doc = documented();
    let mut missing = Vec::new();
    let mut need = |name: &str, what: &str| {
        if !doc.contains(&format!("`{name}`")) {
            missing.push(format!("{what} {name}"));
        }
    };
    let summary = read_summary(&out);
    for (k, v) in summary.as_object().unwrap() {
        need(k, "summary.json key");
        if let Some(inner) = v.as_object() {
            for k in inner.keys() {
                need(k, "summary.json key");
            }
        }
    }
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    for c in history.lines().next().unwrap().split(',') {
        need(c, "history.csv column");
    }
    let mut arrays = BTreeSet::new();
    let mut files = 0;
    for e in std::fs::read_dir(out.join("vtk")).unwrap() {
        let p = e.unwrap().path();
        if matches!(p.extension().and_then(|x| x.to_str()), Some("vtp" | "vtu")) {
            vtk_arrays(&p, &mut arrays);
            files += 1;
        }
    }
    assert!(files >= 3, "expected particles, membrane and walls files");
    // The points' and cells' own arrays are the format's, not data a user reads.
    for a in &arrays {
        if !matches!(
            a.as_str(),
            "Points" | "points" | "connectivity" | "offsets" | "types"
        ) {
            need(a, "VTK array");
        }
    }
    for p in ["particles.pvd", "membrane.pvd", "scene.toml", "plan.txt"] {
        assert!(out.join(p).is_file(), "the run wrote no {p}");
        need(p, "run folder file");
    }
    for e in std::fs::read_dir(out.join("plots")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        need(&format!("plots/{name}"), "plot");
    }
    assert!(
        missing.is_empty(),
        "docs/outputs.md does not document: {missing:?}"
    );
}
