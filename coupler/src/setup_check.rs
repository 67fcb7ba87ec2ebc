//! The coupler's check of a participant's setup reply against the setup it sent.
//!
//! A reply is taken at its word only where the contract leaves the choice to the participant
//! (its plan, its stable step, its sub-steps); everything the coupler relies on later is
//! checked here, before step 0: the counts (they size every exchange and land in
//! `summary.json`), the returned mesh (the contact search, the gas domain and the fluid's
//! membrane boundary are built on it), a finite positive stable step, at least one sub-step and
//! finite initial diagnostics (the energy audit starts from them). A violation is refused with
//! a message naming the field, the value received and what was expected; the caller adds the
//! solver (name and version) and the stage ([`crate::driver::RunError::Setup`]).
//!
//! The contract itself is in `docs/structure-solver.md` ("The setup reply").

use crate::driver::{Endpoint, RunError};
use protocol::geometry::TriMesh;
use protocol::participant::{Diagnostics, SetupReply};
use protocol::setup::StructureSetup;

/// What a reply must agree with: taken from the setup the coupler sent.
#[derive(Debug, Clone, Copy)]
pub struct Expected<'a> {
    /// `points`: fluid particles, or mesh nodes.
    pub points: u64,
    /// What `points` counts (for messages): "fluid particles", "mesh nodes".
    pub points_are: &'static str,
    /// `secondary`: wall particles, or triangles.
    pub secondary: u64,
    pub secondary_are: &'static str,
    /// The mesh sent, when the reply must return the mesh it simulates (the structure role).
    pub mesh: Option<&'a TriMesh>,
}

/// What a structure participant's reply must agree with.
pub fn structure(sent: &StructureSetup) -> Expected<'_> {
    Expected {
        points: sent.mesh.positions.len() as u64,
        points_are: "mesh nodes",
        secondary: sent.mesh.triangles.len() as u64,
        secondary_are: "triangles",
        mesh: Some(&sent.mesh),
    }
}

/// What the fluid participant's reply must agree with.
pub fn fluid(sent: &fluid::setup::FluidSetup) -> Expected<'static> {
    Expected {
        points: sent.particles.len() as u64,
        points_are: "fluid particles",
        secondary: sent.walls.len() as u64,
        secondary_are: "wall particles",
        mesh: None,
    }
}

/// [`check_reply`] for the reply of `ep`: a violation is the run's error at setup, naming the
/// solver.
pub fn accept(ep: &dyn Endpoint, reply: &SetupReply, expected: &Expected) -> Result<(), RunError> {
    check_reply(reply, expected).map_err(|message| RunError::Setup {
        role: ep.role(),
        solver: Some(ep.solver()),
        message,
    })
}

/// Checks `reply` against `expected`; the first violation found, as a sentence.
pub fn check_reply(reply: &SetupReply, expected: &Expected) -> Result<(), String> {
    let field = |name: &str, value: String, wanted: String| {
        Err(format!(
            "setup reply field `{name}` = {value}, expected {wanted}"
        ))
    };
    if reply.points != expected.points {
        return field(
            "points",
            reply.points.to_string(),
            format!(
                "{} (the {} of the setup it was sent)",
                expected.points, expected.points_are
            ),
        );
    }
    if reply.secondary != expected.secondary {
        return field(
            "secondary",
            reply.secondary.to_string(),
            format!(
                "{} (the {} of the setup it was sent)",
                expected.secondary, expected.secondary_are
            ),
        );
    }
    if !(reply.stable_dt.is_finite() && reply.stable_dt > 0.0) {
        return field(
            "stable_dt",
            format!("{:e}", reply.stable_dt),
            "a finite time step > 0 s (the participant's own stable step)".into(),
        );
    }
    if reply.substeps < 1 {
        return field(
            "substeps",
            reply.substeps.to_string(),
            "at least 1 (sub-steps per coupling step)".into(),
        );
    }
    if let Some(sent) = expected.mesh {
        let Some(mesh) = &reply.mesh else {
            return field(
                "mesh",
                "None".into(),
                "the mesh the participant simulates (Some; the contact search is built on it)"
                    .into(),
            );
        };
        check_mesh(mesh, sent)?;
    }
    check_diagnostics(&reply.initial)
}

/// The returned mesh: the sent one's nodes (finite positions, possibly moved), its triangles
/// and fixed nodes unchanged (the contact search's orientation and the glued ring rely on
/// them).
fn check_mesh(mesh: &TriMesh, sent: &TriMesh) -> Result<(), String> {
    let n = sent.positions.len();
    let bad = |name: &str, value: String, wanted: String| {
        Err(format!(
            "setup reply field `mesh.{name}` = {value}, expected {wanted}"
        ))
    };
    if mesh.positions.len() != n {
        return bad(
            "positions",
            format!("{} nodes", mesh.positions.len()),
            format!("{n} nodes (the mesh it was sent)"),
        );
    }
    if let Some((i, p)) = mesh
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| p.iter().any(|v| !v.is_finite()))
    {
        return bad(
            &format!("positions[{i}]"),
            format!("{p:?}"),
            "finite coordinates [m]".into(),
        );
    }
    if mesh.triangles.len() != sent.triangles.len() {
        return bad(
            "triangles",
            format!("{} triangles", mesh.triangles.len()),
            format!("{} triangles (the mesh it was sent)", sent.triangles.len()),
        );
    }
    for (k, (t, s)) in mesh.triangles.iter().zip(&sent.triangles).enumerate() {
        if let Some(&v) = t.iter().find(|&&v| v as usize >= n) {
            return bad(
                &format!("triangles[{k}]"),
                format!("{t:?}"),
                format!("node indices in 0..{n} (node {v} does not exist)"),
            );
        }
        if t != s {
            return bad(
                &format!("triangles[{k}]"),
                format!("{t:?}"),
                format!(
                    "{s:?}, the triangle it was sent (node order and winding toward the gas are the contact's orientation)"
                ),
            );
        }
    }
    if let Some(&f) = mesh.fixed.iter().find(|&&f| f as usize >= n) {
        return bad(
            "fixed",
            format!("a list holding node {f}"),
            format!("node indices in 0..{n}"),
        );
    }
    if mesh.fixed != sent.fixed {
        return bad(
            "fixed",
            format!("{} nodes", mesh.fixed.len()),
            format!(
                "the {} fixed nodes it was sent, in order (the ring glued to the tank)",
                sent.fixed.len()
            ),
        );
    }
    Ok(())
}

/// The initial diagnostics the energy audit starts from: finite, of the right sign where the
/// contract gives one, and the accumulated flows (work, damping, load work) 0 at t = 0.
fn check_diagnostics(d: &Diagnostics) -> Result<(), String> {
    let refuse = |name: &str, v: f64, wanted: &str| {
        Err(format!(
            "setup reply field `initial.{name}` = {v:e}, expected {wanted}"
        ))
    };
    for (name, v, non_negative) in [
        ("mass", d.mass, true),
        ("internal_energy", d.internal_energy, false),
        ("kinetic_energy", d.kinetic_energy, true),
        ("strain_energy", d.strain_energy, false),
    ] {
        if !v.is_finite() || (non_negative && v < 0.0) {
            let wanted = if non_negative {
                "a finite non-negative value"
            } else {
                "a finite value"
            };
            return refuse(name, v, wanted);
        }
    }
    for (name, v) in [
        ("external_work", d.external_work),
        ("damping_loss", d.damping_loss),
        ("pressure_work", d.pressure_work),
    ] {
        if v != 0.0 {
            return refuse(name, v, "0 (accumulated from t = 0 on)");
        }
    }
    if let Some(k) = d.momentum.iter().position(|v| !v.is_finite()) {
        return refuse(&format!("momentum[{k}]"), d.momentum[k], "a finite value");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> TriMesh {
        TriMesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2], [1, 3, 2]],
            fixed: vec![0],
        }
    }

    fn good(m: &TriMesh) -> SetupReply {
        SetupReply {
            points: 4,
            secondary: 2,
            stable_dt: 1e-6,
            substeps: 1,
            mesh: Some(m.clone()),
            initial: Diagnostics {
                mass: 1.0,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    fn expected(m: &TriMesh) -> Expected<'_> {
        Expected {
            points: 4,
            points_are: "mesh nodes",
            secondary: 2,
            secondary_are: "triangles",
            mesh: Some(m),
        }
    }

    fn refused(change: impl FnOnce(&mut SetupReply)) -> String {
        let m = mesh();
        let mut r = good(&m);
        change(&mut r);
        check_reply(&r, &expected(&m)).unwrap_err()
    }

    #[test]
    fn a_truthful_reply_passes_and_moved_nodes_are_allowed() {
        let m = mesh();
        check_reply(&good(&m), &expected(&m)).unwrap();
        let mut r = good(&m);
        r.mesh.as_mut().unwrap().positions[3][2] = 0.25;
        check_reply(&r, &expected(&m)).unwrap();
    }

    #[test]
    fn each_violation_names_field_value_and_expectation() {
        let cases: Vec<(String, &[&str])> = vec![
            (
                refused(|r| r.points = 1004),
                &["`points` = 1004", "expected 4"],
            ),
            (
                refused(|r| r.secondary = 0),
                &["`secondary` = 0", "expected 2"],
            ),
            (
                refused(|r| r.stable_dt = f64::NAN),
                &["`stable_dt` = NaN", "> 0"],
            ),
            (refused(|r| r.stable_dt = 0.0), &["`stable_dt` = 0e0"]),
            (
                refused(|r| r.substeps = 0),
                &["`substeps` = 0", "at least 1"],
            ),
            (refused(|r| r.mesh = None), &["`mesh` = None"]),
            (
                refused(|r| r.mesh.as_mut().unwrap().triangles[1] = [1, 7, 2]),
                &["`mesh.triangles[1]` = [1, 7, 2]", "0..4"],
            ),
            (
                refused(|r| r.mesh.as_mut().unwrap().triangles[0] = [0, 2, 1]),
                &["`mesh.triangles[0]` = [0, 2, 1]", "expected [0, 1, 2]"],
            ),
            (
                refused(|r| {
                    r.mesh
                        .as_mut()
                        .unwrap()
                        .positions
                        .pop()
                        .map(|_| ())
                        .unwrap()
                }),
                &["`mesh.positions` = 3 nodes", "4 nodes"],
            ),
            (
                refused(|r| r.mesh.as_mut().unwrap().fixed = vec![9]),
                &["`mesh.fixed`", "node 9"],
            ),
            (
                refused(|r| r.initial.kinetic_energy = f64::INFINITY),
                &["`initial.kinetic_energy` = inf", "finite"],
            ),
            (
                refused(|r| r.initial.damping_loss = -1.0),
                &["`initial.damping_loss` = -1e0", "expected 0"],
            ),
            (
                refused(|r| r.initial.momentum[2] = f64::NAN),
                &["`initial.momentum[2]` = NaN"],
            ),
        ];
        for (message, needles) in cases {
            for n in needles {
                assert!(message.contains(n), "{n:?} not in: {message}");
            }
        }
    }

    #[test]
    fn without_an_expected_mesh_none_is_fine() {
        let m = mesh();
        let mut r = good(&m);
        r.mesh = None;
        let e = Expected {
            mesh: None,
            ..expected(&m)
        };
        check_reply(&r, &e).unwrap();
    }
}
