//! `coupler verify --quick` as a user runs it: every verification case (`coupler::verify::
//! CASES`, `free-expansion` included), one entry each in `verify.json` in the stable order,
//! each within its tolerance, exit status 0. This is where CI runs every case; the libraries'
//! own tests run the cases whose full size is cheap at full size (`struct-proc/tests/
//! verification.rs`, `fluid-proc/tests/verification.rs`, `coupler/tests/contact_bounce.rs`).

use std::path::PathBuf;
use std::process::Command;

#[test]
fn coupler_verify_quick_passes_every_case() {
    let dir: PathBuf = std::env::temp_dir().join(format!("coupler-verify-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_coupler"))
        .args(["verify", "--quick", "--out"])
        .arg(&dir)
        .output()
        .expect("start coupler verify");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join("verify.json")).expect("verify.json written");
    let v: serde_json::Value = serde_json::from_str(&text).expect("verify.json is JSON");
    let cases = v["cases"].as_array().expect("cases");
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(names, coupler::verify::CASES, "verify.json's cases");
    let mut missed = Vec::new();
    for c in cases {
        let (value, tol) = (c["value"].as_f64(), c["tolerance"].as_f64().unwrap());
        let within = value.is_some_and(|x| x.is_finite() && x <= tol);
        if !(within && c["passed"] == true) {
            missed.push(format!(
                "{}: value {:?}, tolerance {tol:e}, passed {} ({})",
                c["name"], value, c["passed"], c["metric"]
            ));
        }
    }
    assert!(missed.is_empty(), "cases missed:\n{}", missed.join("\n"));
    assert!(
        out.status.success(),
        "coupler verify exited with {} although every case passed",
        out.status
    );
    let _ = std::fs::remove_dir_all(&dir);
}
