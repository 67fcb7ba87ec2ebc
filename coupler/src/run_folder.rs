//! The files that make a run folder reproducible: `scene.toml`, the scene as it ran (every key,
//! resolved: defaults filled in, the time step, step count and penalty in force, the command
//! line's `--steps` and `--structure` folded in), so that `coupler run DIR/scene.toml` repeats
//! the run bit for bit; and `plan.txt`, the run plan one line each.

use crate::driver::RunError;
use crate::scene::Scene;
use std::path::Path;

/// The scene as it runs with `steps` steps and the structure command `structure_command`: the
/// step count in force is `run.steps` (a scene gives `run.steps` or `run.end_time`, and the
/// command line's `--steps` wins over both), so `run.end_time` is dropped.
pub fn resolved(scene: &Scene, steps: u64, structure_command: Option<&str>) -> Scene {
    let mut s = scene.clone();
    s.run.end_time = None;
    s.run.steps = steps;
    if s.structure.command.is_none() || structure_command.is_some() {
        s.structure.command = structure_command.map(str::to_string);
    }
    if s.structure.command.is_some() {
        // An external solver takes its own options; the gap derived for the built-in film
        // is not its key.
        s.film.self_contact = 0.0;
    }
    s
}

/// The TOML text of `scene.toml`: a comment, then every key of the resolved scene. Parsing it
/// gives `scene` again, value for value (every derived key is written, so the derivations of
/// `numerics::resolve` find the values in force already in place).
pub fn scene_toml(scene: &Scene) -> Result<String, String> {
    let body = toml::to_string(scene).map_err(|e| format!("cannot write the scene: {e}"))?;
    Ok(format!(
        "# The scene of this run as it ran: every key, with run.dt, run.steps and contact.penalty\n\
         # in force and the command line's --steps and --structure folded in.\n\
         # `coupler run <this file>` repeats the run (same state_hash in summary.json).\n\n{body}"
    ))
}

/// Writes `dir/scene.toml` for the run of `scene` with `steps` steps.
pub fn write_scene(
    dir: &Path,
    scene: &Scene,
    steps: u64,
    structure_command: Option<&str>,
) -> Result<(), RunError> {
    let text = scene_toml(&resolved(scene, steps, structure_command)).map_err(RunError::Other)?;
    write(dir, "scene.toml", &text)
}

/// Writes `dir/plan.txt`, one line of the plan each.
pub fn write_plan(dir: &Path, plan: &[String]) -> Result<(), RunError> {
    let mut text = plan.join("\n");
    text.push('\n');
    write(dir, "plan.txt", &text)
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), RunError> {
    crate::output::write_atomic(&dir.join(name), |w| w.write_all(text.as_bytes()))
        .map_err(|e| RunError::Other(format!("cannot write {}: {e}", dir.join(name).display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_scene_reads_back_as_it_was_resolved() {
        for (name, src) in crate::scene::SHIPPED {
            let parsed = Scene::parse(src, name).unwrap();
            let scene = resolved(&parsed, parsed.run.steps, None);
            let text = scene_toml(&scene).unwrap();
            let again =
                Scene::parse(&text, "scene.toml").unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
            // Every key is explicit in the file: nothing is derived when it is read back.
            assert!(again.derivations.is_empty(), "{name}");
            let scene = Scene {
                derivations: Vec::new(),
                ..scene
            };
            assert_eq!(again, scene, "{name}:\n{text}");
        }
    }

    #[test]
    fn the_command_line_is_folded_in() {
        let src = "name = \"x\"\n[run]\ndt = 1e-6\nend_time = 1e-3\n";
        let scene = Scene::parse(src, "x.toml").unwrap();
        assert_eq!(scene.run.steps, 1000);
        let r = resolved(&scene, 40, Some("my-solver --fast"));
        let again = Scene::parse(&scene_toml(&r).unwrap(), "scene.toml").unwrap();
        assert_eq!(again.run.steps, 40);
        assert_eq!(again.structure.command.as_deref(), Some("my-solver --fast"));
        // Without overrides: the steps the end time gave, the rest as it was.
        let same = Scene::parse(&scene_toml(&resolved(&scene, 1000, None)).unwrap(), "s").unwrap();
        assert_eq!(same.run.end_time, None);
        assert_eq!(
            same,
            Scene {
                run: crate::scene::Run {
                    end_time: None,
                    ..scene.run.clone()
                },
                derivations: Vec::new(),
                ..scene
            }
        );
    }
}
