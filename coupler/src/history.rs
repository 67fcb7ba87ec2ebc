//! `history.csv`: one row per output interval, also kept in memory for the run's plots.
//! Each row is flushed as it is written, so a run that fails keeps what it had.

use crate::contact::collide::CollisionStats;
use crate::contact::ContactForces;
use crate::output::csv::CsvWriter;
use protocol::participant::StateReport;
use std::path::Path;

/// Column names, in order.
pub const COLUMNS: &[&str] = &[
    "step",
    "time",
    "pressure_mean",
    "pressure_min",
    "pressure_max",
    "number_density_mean",
    "number_density_min",
    "number_density_max",
    "neighbours_mean",
    "neighbours_min",
    "h_min",
    "h_max",
    "entropy_ratio_min",
    "entropy_ratio_max",
    "gas_internal_energy",
    "gas_kinetic_energy",
    "membrane_strain_energy",
    "membrane_kinetic_energy",
    "penalty_energy",
    "total_energy",
    "energy_drift",
    "gas_mass",
    "contacts",
    "fallback_contacts",
    "max_penetration",
    "collisions",
    "unresolved_crossings",
    "tracked_pressure",
    "tracked_number_density",
    "tracked_x",
    "tracked_y",
    "tracked_z",
    "taut",
    "wrinkled",
    "slack",
    "enclosed_volume",
    "stress_max",
    "fluid_external_work",
    "structure_external_work",
    "fluid_substeps",
    "fluid_retried_steps",
    "self_contacts",
    "self_contact_closest",
    "gas_volume",
    "pressure_thermodynamic",
    "p_adiabatic_current",
    "p_isothermal_current",
    "damping_loss",
    "pressure_work",
];

pub struct History {
    file: CsvWriter,
    /// Rows as written (for plots).
    pub rows: Vec<Vec<f64>>,
    /// The gas's volumes: the thermodynamic mean pressure and the estimates for the current
    /// volume of each row.
    pub gas: crate::pressure::GasVolume,
}

impl History {
    /// Create `path`; when resuming from the checkpoint at step `resume_from`, keep the rows of
    /// the steps before it (the resumed loop writes the checkpoint's own row again) and append.
    pub fn open(path: &Path, resume_from: Option<u64>) -> std::io::Result<History> {
        let file = match resume_from {
            Some(step) => CsvWriter::resume(path, COLUMNS, step as f64 - 0.5)?,
            None => CsvWriter::create(path, COLUMNS)?,
        };
        let mut rows = Vec::new();
        if resume_from.is_some() {
            for line in std::fs::read_to_string(path)?.lines().skip(1) {
                let row: Vec<f64> = line.split(',').filter_map(|v| v.parse().ok()).collect();
                if row.len() == COLUMNS.len() {
                    rows.push(row);
                }
            }
        }
        Ok(History {
            file,
            rows,
            gas: Default::default(),
        })
    }

    /// Append the row of the state at `step`. reports[0] is the fluid, reports[1] the structure.
    pub fn row(
        &mut self,
        step: u64,
        time: f64,
        reports: &[StateReport],
        contact: &ContactForces,
        collisions: &CollisionStats,
        penalty_energy: f64,
        energy_initial: f64,
    ) {
        let f = &reports[0].diagnostics;
        let s = reports.get(1).map(|r| r.diagnostics).unwrap_or_default();
        let total = f.internal_energy
            + f.kinetic_energy
            + s.strain_energy
            + s.kinetic_energy
            + penalty_energy;
        // Audited: damping credited, pressure-load work debited (`crate::audit`).
        let drift = crate::audit::drift(total, reports, energy_initial);
        let (damping, load) = crate::audit::flows(reports);
        let st = &contact.stats;
        let (adiabatic, isothermal) = self.gas.estimates(s.enclosed_volume);
        let row = vec![
            step as f64,
            time,
            f.pressure_mean,
            f.pressure_min,
            f.pressure_max,
            f.number_density_mean,
            f.number_density_min,
            f.number_density_max,
            f.neighbours_mean,
            f.neighbours_min,
            f.h_min,
            f.h_max,
            f.entropy_ratio_min,
            f.entropy_ratio_max,
            f.internal_energy,
            f.kinetic_energy,
            s.strain_energy,
            s.kinetic_energy,
            penalty_energy,
            total,
            drift,
            f.mass,
            st.contacts as f64,
            st.fallback_contacts as f64,
            st.max_penetration,
            collisions.returned as f64,
            collisions.unresolved as f64,
            f.tracked_pressure,
            f.tracked_number_density,
            f.tracked_position[0],
            f.tracked_position[1],
            f.tracked_position[2],
            s.taut,
            s.wrinkled,
            s.slack,
            s.enclosed_volume,
            s.stress_max,
            f.external_work,
            s.external_work,
            f.substeps,
            f.retried_steps,
            s.self_contacts,
            s.self_contact_closest,
            self.gas.gas_volume(s.enclosed_volume),
            self.gas.mean_pressure(f, s.enclosed_volume),
            adiabatic,
            isothermal,
            damping,
            load,
        ];
        // A failed write must not stop the physics (each row is flushed as it is written).
        let _ = self.file.row_f64(&row);
        self.rows.push(row);
    }

    /// Rows are flushed as they are written; kept for the callers' symmetry with other outputs.
    pub fn flush(&mut self) {}

    /// The (time, value) series of a column.
    pub fn series(&self, column: &str) -> Vec<(f64, f64)> {
        let k = COLUMNS
            .iter()
            .position(|c| *c == column)
            .expect("known column");
        self.rows.iter().map(|r| (r[1], r[k])).collect()
    }
}

/// Mean of a column of the history.csv at `path` over its last fifth of rows (None: no such
/// file or column, or no rows).
pub fn late_mean(path: &Path, column: &str) -> Option<f64> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let k = lines.next()?.split(',').position(|c| c == column)?;
    let col: Vec<f64> = lines
        .filter_map(|l| l.split(',').nth(k).and_then(|v| v.parse().ok()))
        .collect();
    let late = &col[col.len() * 4 / 5..];
    (!late.is_empty()).then(|| late.iter().sum::<f64>() / late.len() as f64)
}
