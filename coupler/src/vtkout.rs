//! ParaView output of a run: `particles_NNNNNN.vtp` (fluid), `walls.vtp` (fixed wall particles,
//! once), `membrane_NNNNNN.vtu` (film with stress, strain and wrinkle state), and one `.pvd`
//! time series per kind, rewritten after each frame so that an interrupted run stays readable.

use crate::output::vtk::{write_vtp, write_vtu, PvdSeries};
use protocol::geometry::TriMesh;
use protocol::participant::OutputFrame;
use std::path::{Path, PathBuf};

pub struct VtkOutput {
    dir: PathBuf,
    mesh: Option<TriMesh>,
    particles: PvdSeries,
    membrane: PvdSeries,
    walls_written: bool,
}

impl VtkOutput {
    /// New series; when resuming at time `resume_time`, the existing series are kept up to
    /// (excluding) that time, whose frame the resumed run writes again.
    pub fn new(dir: &Path, mesh: Option<TriMesh>, resume_time: Option<f64>) -> VtkOutput {
        let series = |name: &str| -> PvdSeries {
            let path = dir.join(name);
            match resume_time {
                Some(t) => match PvdSeries::load(&path) {
                    Ok(mut s) => {
                        let keep = t - 0.5 * t.abs().max(f64::MIN_POSITIVE) * 1e-9;
                        let _ = s.truncate_after(keep);
                        s
                    }
                    Err(_) => PvdSeries::new(path),
                },
                None => PvdSeries::new(path),
            }
        };
        VtkOutput {
            particles: series("particles.pvd"),
            membrane: series("membrane.pvd"),
            dir: dir.join("vtk"),
            mesh,
            walls_written: resume_time.is_some() && dir.join("vtk/walls.vtp").is_file(),
        }
    }

    /// frames[0]: fluid, frames[1]: structure (if any).
    pub fn write(&mut self, step: u64, time: f64, frames: &[OutputFrame]) -> std::io::Result<()> {
        std::fs::create_dir_all(&self.dir)?;
        let fluid = &frames[0];
        if !self.walls_written && !fluid.fixed_points.is_empty() {
            write_vtp(&self.dir.join("walls.vtp"), &fluid.fixed_points, &[])?;
            self.walls_written = true;
        }
        let name = format!("particles_{step:06}.vtp");
        write_vtp(&self.dir.join(&name), &fluid.positions, &fluid.point_fields)?;
        self.particles.add(time, &format!("vtk/{name}"))?;
        if let (Some(frame), Some(mesh)) = (frames.get(1), self.mesh.as_ref()) {
            let name = format!("membrane_{step:06}.vtu");
            write_vtu(
                &self.dir.join(&name),
                &frame.positions,
                &mesh.triangles,
                &frame.point_fields,
                &frame.cell_fields,
            )?;
            self.membrane.add(time, &format!("vtk/{name}"))?;
        }
        Ok(())
    }
}
