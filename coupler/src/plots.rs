//! The run's PNG plots (`plots/*.png`): the paper's two figures (pressure and number density of
//! the tracked particle), the mean pressure (κ − 1) U/V against the adiabatic and isothermal
//! estimates for the gas's current volume (`crate::pressure`), and
//! the energy and mass audit.

use crate::history::History;
use crate::output::plot::{write_png, HLine, Plot, Series, Style};
use crate::summary::Summary;
use std::path::Path;

fn line(label: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        label: label.to_string(),
        points,
        style: Style::Line,
        emphasis: false,
    }
}

/// Writes every plot of a run into `dir/plots/`.
pub fn write_run_plots(dir: &Path, h: &History, s: &Summary) -> std::io::Result<()> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)?;
    let ms = |v: Vec<(f64, f64)>, scale: f64| -> Vec<(f64, f64)> {
        v.into_iter().map(|(t, y)| (t * 1e3, y * scale)).collect()
    };
    let (w, ht) = (900, 560);
    write_png(
        &Plot {
            title: "Pressure of the tracked particle".into(),
            x_label: "time [ms]".into(),
            y_label: "pressure [kPa]".into(),
            log_x: false,
            log_y: false,
            series: vec![line(
                "tracked particle",
                ms(h.series("tracked_pressure"), 1e-3),
            )],
            hlines: vec![
                HLine {
                    label: "adiabatic estimate, final V".into(),
                    y: s.p_adiabatic * 1e-3,
                },
                HLine {
                    label: "isothermal estimate, final V".into(),
                    y: s.p_isothermal * 1e-3,
                },
            ],
        },
        &plots.join("tracked_pressure.png"),
        w,
        ht,
    )?;
    write_png(
        &Plot {
            title: "Number density of the tracked particle".into(),
            x_label: "time [ms]".into(),
            y_label: "number density [1/mm^3]".into(),
            log_x: false,
            log_y: false,
            series: vec![
                line(
                    "tracked particle",
                    ms(h.series("tracked_number_density"), 1e-9),
                ),
                line(
                    "mean over particles",
                    ms(h.series("number_density_mean"), 1e-9),
                ),
            ],
            hlines: vec![],
        },
        &plots.join("tracked_number_density.png"),
        w,
        ht,
    )?;
    write_png(
        &Plot {
            title: "Mean gas pressure against the estimates for the current volume".into(),
            x_label: "time [ms]".into(),
            y_label: "pressure [kPa]".into(),
            log_x: false,
            log_y: false,
            series: vec![
                line(
                    "mean (k-1) U/V",
                    ms(h.series("pressure_thermodynamic"), 1e-3),
                ),
                line("mass-weighted mean", ms(h.series("pressure_mean"), 1e-3)),
                line(
                    "adiabatic estimate, current V",
                    ms(h.series("p_adiabatic_current"), 1e-3),
                ),
                line(
                    "isothermal estimate, current V",
                    ms(h.series("p_isothermal_current"), 1e-3),
                ),
            ],
            hlines: vec![],
        },
        &plots.join("mean_pressure.png"),
        w,
        ht,
    )?;
    write_png(
        &Plot {
            title: "Energy audit".into(),
            x_label: "time [ms]".into(),
            y_label: "energy [J]".into(),
            log_x: false,
            log_y: false,
            series: vec![
                line("total", ms(h.series("total_energy"), 1.0)),
                line("gas internal", ms(h.series("gas_internal_energy"), 1.0)),
                line("gas kinetic", ms(h.series("gas_kinetic_energy"), 1.0)),
                line(
                    "membrane strain",
                    ms(h.series("membrane_strain_energy"), 1.0),
                ),
                line(
                    "membrane kinetic",
                    ms(h.series("membrane_kinetic_energy"), 1.0),
                ),
                line("penalty", ms(h.series("penalty_energy"), 1.0)),
            ],
            hlines: vec![],
        },
        &plots.join("energy.png"),
        w,
        ht,
    )?;
    let m0 = s.mass_initial.max(f64::MIN_POSITIVE);
    write_png(
        &Plot {
            title: "Relative drift of total energy and gas mass".into(),
            x_label: "time [ms]".into(),
            y_label: "relative drift".into(),
            log_x: false,
            log_y: false,
            series: vec![
                line("energy", ms(h.series("energy_drift"), 1.0)),
                line(
                    "mass",
                    ms(h.series("gas_mass"), 1.0)
                        .into_iter()
                        .map(|(t, m)| (t, m / m0 - 1.0))
                        .collect(),
                ),
            ],
            hlines: vec![],
        },
        &plots.join("conservation.png"),
        w,
        ht,
    )?;
    Ok(())
}
