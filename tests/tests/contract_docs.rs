//! The participant contract reads the same in the code and in the documentation:
//! `docs/structure-solver.md` is the documentation of `protocol::contract` (included verbatim),
//! and every name the code defines for a participant — capabilities, setup and reply fields,
//! diagnostics, step-input fields, the option keys of the bundled models and the one the
//! coupler adds, the fields the coupler's setup check refuses — appears in it; the formulas of
//! the impulse, the work and the audit are the same in the doc and in the code's docs; no
//! text in the repository still calls the forces "held constant".

use protocol::geometry::TriMesh;
use protocol::participant::{capability, Diagnostics, SetupReply, StepInput};
use protocol::setup::{Material, PressureLoad, StructureSetup};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn doc() -> String {
    read("docs/structure-solver.md")
}

/// The keys of a value serialised as a JSON object.
fn keys<T: serde::Serialize>(v: &T) -> Vec<String> {
    match serde_json::to_value(v).unwrap() {
        serde_json::Value::Object(m) => m.keys().cloned().collect(),
        other => panic!("not an object: {other}"),
    }
}

fn assert_named(what: &str, names: &[String], text: &str) {
    let missing: Vec<&String> = names
        .iter()
        .filter(|n| !text.contains(&format!("`{n}`")) && !text.contains(&format!("\"{n}\"")))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/structure-solver.md does not name these {what}: {missing:?}"
    );
}

fn setup() -> StructureSetup {
    StructureSetup {
        scene: "x".into(),
        mesh: TriMesh::default(),
        material: Material {
            young: 1.0,
            poisson: 0.3,
            thickness: 1.0,
            density: 1.0,
        },
        dt: 1.0,
        damping: 0.0,
        prestress: 0.0,
        pressure_load: PressureLoad::None,
        wrinkling: true,
        options: Vec::new(),
    }
}

#[test]
fn the_crate_docs_are_the_user_docs() {
    let module = read("protocol/src/contract.rs");
    assert!(
        module.contains("#![doc = include_str!(\"../../docs/structure-solver.md\")]"),
        "protocol::contract does not include docs/structure-solver.md:\n{module}"
    );
    let lib = read("protocol/src/lib.rs");
    assert!(
        lib.contains("pub mod contract;"),
        "protocol::contract is gone"
    );
}

#[test]
fn every_capability_is_documented() {
    let names: Vec<String> = capability::ALL.iter().map(|s| s.to_string()).collect();
    assert_named("capabilities", &names, &doc());
    // And in the trait's own documentation.
    let participant = read("protocol/src/participant.rs");
    for n in capability::ALL {
        assert!(
            participant.contains(&format!("`\"{n}\"`")),
            "Participant::capabilities does not name \"{n}\""
        );
    }
}

#[test]
fn every_field_a_participant_sees_or_sends_is_documented() {
    let d = doc();
    let s = setup();
    assert_named("setup fields", &keys(&s), &d);
    assert_named("material fields", &keys(&s.material), &d);
    assert_named("mesh fields", &keys(&s.mesh), &d);
    assert_named("setup reply fields", &keys(&SetupReply::default()), &d);
    assert_named("step input fields", &keys(&StepInput::default()), &d);
    assert_named("diagnostics", &keys(&Diagnostics::default()), &d);
    for kind in ["None", "Constant", "ControlVolume"] {
        assert!(d.contains(&format!("`{kind}")), "pressure load {kind}");
    }
    for f in ["FINAL", "OUTPUT_NEXT"] {
        assert!(d.contains(&format!("flags::{f}")), "flag {f}");
    }
}

#[test]
fn every_option_key_of_the_bundled_models_and_of_the_coupler_is_documented() {
    // The models list the keys they accept when refusing an unknown one.
    let mut keys_seen = Vec::new();
    for model in membrane::models::MODEL_NAMES {
        let mut m = membrane::models::by_name(model).unwrap();
        let mut s = setup();
        s.mesh = TriMesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            fixed: vec![],
        };
        s.options = vec!["no-such-key=1".into()];
        let e = m.setup(s).unwrap_err().to_string();
        let allowed = e
            .split("allowed: ")
            .nth(1)
            .unwrap_or_else(|| panic!("{model}: {e}"));
        for k in allowed.split(", ").filter(|k| *k != "none") {
            keys_seen.push(k.trim().to_string());
        }
    }
    assert!(keys_seen.len() >= 4, "{keys_seen:?}");
    // The one key the coupler derives from the scene.
    let scene =
        coupler::scene::Scene::parse("name = \"x\"\n[film]\nself_contact = 1.0e-3\n", "x.toml")
            .unwrap();
    let built = coupler::build::build(&scene).unwrap();
    for o in built.structure.unwrap().options {
        keys_seen.push(o.split('=').next().unwrap().to_string());
    }
    keys_seen.sort();
    keys_seen.dedup();
    assert_named("option keys", &keys_seen, &doc());
    // …which an external solver never gets: the scene check refuses the combination.
    let e = coupler::scene::Scene::parse(
        "name = \"x\"\n[film]\nself_contact = 1.0e-3\n[structure]\ncommand = \"x\"\n",
        "x.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("self_contact"), "{e}");
}

#[test]
fn the_formulas_are_the_same_in_the_doc_and_the_code() {
    let d = doc();
    for formula in [
        "v_i ← v_i + F_i Δt / m_i",
        "W += Σ_i (F_i·v_i Δt + |F_i Δt|² / (2 m_i))",
        "energy_drift = (E + Σ damping_loss − Σ pressure_work − E₀) / E₀",
        "**≥ 0**",
    ] {
        assert!(d.contains(formula), "the doc lost {formula:?}");
    }
    let participant = read("protocol/src/participant.rs");
    assert!(participant.contains("Σ (F·v Δt + |F Δt|²/(2m))"));
    assert!(participant.contains("v ← v + F Δt/m"));
    let audit = read("coupler/src/audit.rs");
    assert!(audit.contains("drift = (E + Σ damping_loss − Σ pressure_work − E₀) / E₀"));
}

#[test]
fn the_setup_check_refuses_what_the_doc_says() {
    // Each refused field of the reply is in the doc's reply table.
    let src = read("coupler/src/setup_check.rs");
    let d = doc();
    let table_start = d.find("## The setup reply").unwrap();
    let table = &d[table_start..d[table_start..].find("## Capabilities").unwrap() + table_start];
    for field in [
        "points",
        "secondary",
        "stable_dt",
        "substeps",
        "mesh",
        "mass",
        "kinetic_energy",
        "external_work",
        "damping_loss",
        "pressure_work",
        "momentum",
    ] {
        assert!(src.contains(field), "setup_check does not check {field}");
        assert!(
            table.contains(&format!("`{field}`")),
            "the reply table lacks {field}"
        );
    }
}

/// No file the project ships still says the forces are held constant over the step.
#[test]
fn no_text_calls_the_forces_held_constant() {
    let mut stack = vec![root()];
    let mut offenders = Vec::new();
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            // This file names the phrase it looks for.
            if name.starts_with('.')
                || name == "target"
                || name == "runs"
                || name == "contract_docs.rs"
            {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else if name.ends_with(".rs") || name.ends_with(".md") || name.ends_with(".h") {
                let text = std::fs::read_to_string(&p).unwrap_or_default();
                for (i, line) in text.lines().enumerate() {
                    let l = line.to_lowercase();
                    if (l.contains("forces") || l.contains("force "))
                        && (l.contains("held constant") || l.contains("constant over"))
                    {
                        offenders.push(format!("{}:{}: {line}", p.display(), i + 1));
                    }
                }
            }
        }
    }
    assert!(offenders.is_empty(), "{}", offenders.join("\n"));
}
