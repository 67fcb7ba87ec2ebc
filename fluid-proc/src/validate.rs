//! Checks of a [`FluidSetup`] before anything is built: every error names the field and the
//! allowed range.

use crate::setup::*;

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Returns the first problem found, as a sentence naming the field.
pub fn validate(s: &FluidSetup) -> Result<(), String> {
    if !(1..=3).contains(&s.dim) {
        return Err(format!("dim = {} is out of range 1..=3", s.dim));
    }
    if !(s.gas.kappa > 1.0 && s.gas.kappa.is_finite()) {
        return Err(format!("gas.kappa = {} must be > 1", s.gas.kappa));
    }
    if !(s.gas.gas_constant > 0.0 && s.gas.gas_constant.is_finite()) {
        return Err(format!(
            "gas.gas_constant = {} must be > 0",
            s.gas.gas_constant
        ));
    }
    let sc = &s.scheme;
    match sc.smoothing {
        SmoothingLength::Fixed { h } if !(h > 0.0 && h.is_finite()) => {
            return Err(format!("scheme.smoothing.h = {h} must be > 0"));
        }
        SmoothingLength::Variable { eta } if !(eta >= 0.5 && eta <= 3.0) => {
            return Err(format!(
                "scheme.smoothing.eta = {eta} is out of range [0.5, 3]"
            ));
        }
        _ => {}
    }
    if let Formulation::Multiphase { volume_cap } = sc.formulation {
        if !(volume_cap > 0.0) {
            return Err(format!(
                "scheme.formulation.volume_cap = {volume_cap} must be > 0 (infinite: no cap)"
            ));
        }
    }
    if sc.formulation.is_multiphase()
        && (!matches!(sc.smoothing, SmoothingLength::Fixed { .. })
            || sc.density != DensityMode::Continuity
            || matches!(sc.viscosity.switch, ViscositySwitch::Balsara)
            || sc.viscosity.conductivity != 0.0)
    {
        return Err(format!(
            "scheme.formulation = Multiphase needs fixed h, continuity density, no Balsara switch and no conductivity (have {:?}, {:?}, {:?}, conductivity {})",
            sc.smoothing, sc.density, sc.viscosity.switch, sc.viscosity.conductivity
        ));
    }
    if !(sc.courant > 0.0 && sc.courant <= 1.0) {
        return Err(format!(
            "scheme.courant = {} is out of range (0, 1]",
            sc.courant
        ));
    }
    let v = &sc.viscosity;
    if !(v.alpha >= 0.0 && v.alpha <= 10.0) {
        return Err(format!(
            "scheme.viscosity.alpha = {} is out of range [0, 10]",
            v.alpha
        ));
    }
    if !(v.beta >= 0.0 && v.beta <= 20.0) {
        return Err(format!(
            "scheme.viscosity.beta = {} is out of range [0, 20]",
            v.beta
        ));
    }
    if !(v.conductivity >= 0.0 && v.conductivity <= 10.0) {
        return Err(format!(
            "scheme.viscosity.conductivity = {} is out of range [0, 10]",
            v.conductivity
        ));
    }
    if let ViscositySwitch::MorrisMonaghan { alpha_min, decay } = v.switch {
        if !(alpha_min >= 0.0 && alpha_min <= v.alpha) {
            return Err(format!(
                "scheme.viscosity.switch.alpha_min = {alpha_min} is out of range [0, alpha = {}]",
                v.alpha
            ));
        }
        if !(decay > 0.0 && decay <= 1.0) {
            return Err(format!(
                "scheme.viscosity.switch.decay = {decay} is out of range (0, 1]"
            ));
        }
    }
    if sc.threads > 1024 {
        return Err(format!(
            "scheme.threads = {} is out of range 0..=1024",
            sc.threads
        ));
    }
    if s.particles.is_empty() {
        return Err("particles is empty (at least one fluid particle is needed)".into());
    }
    if s.particles.len() > u32::MAX as usize / 2 {
        return Err("particles: too many particles".into());
    }
    for (i, p) in s.particles.iter().enumerate() {
        if !finite3(&p.position) || !finite3(&p.velocity) {
            return Err(format!("particles[{i}]: position/velocity must be finite"));
        }
        if !(p.mass > 0.0 && p.mass.is_finite()) {
            return Err(format!("particles[{i}].mass = {} must be > 0", p.mass));
        }
        if !(p.density > 0.0 && p.density.is_finite()) {
            return Err(format!(
                "particles[{i}].density = {} must be > 0",
                p.density
            ));
        }
        if !(p.internal_energy > 0.0 && p.internal_energy.is_finite()) {
            return Err(format!(
                "particles[{i}].internal_energy = {} must be > 0",
                p.internal_energy
            ));
        }
        for k in s.dim as usize..3 {
            if p.position[k] != 0.0 || p.velocity[k] != 0.0 {
                return Err(format!(
                    "particles[{i}]: coordinate {k} must be 0 in a {}-D setup",
                    s.dim
                ));
            }
        }
    }
    for (i, w) in s.walls.iter().enumerate() {
        if !finite3(&w.position) {
            return Err(format!("walls[{i}].position must be finite"));
        }
        let nn = w.normal.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !((nn - 1.0).abs() < 1e-6) {
            return Err(format!(
                "walls[{i}].normal has length {nn} (must be a unit vector)"
            ));
        }
        if !(1..=8).contains(&w.layer) {
            return Err(format!(
                "walls[{i}].layer = {} is out of range 1..=8",
                w.layer
            ));
        }
        if !(w.mass > 0.0 && w.mass.is_finite()) {
            return Err(format!("walls[{i}].mass = {} must be > 0", w.mass));
        }
        if !(w.density > 0.0 && w.density.is_finite()) {
            return Err(format!("walls[{i}].density = {} must be > 0", w.density));
        }
    }
    for (k, p) in s.periodic.iter().enumerate() {
        if let Some((lo, hi)) = p {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(format!("periodic[{k}] = ({lo}, {hi}) must have min < max"));
            }
            if k >= s.dim as usize {
                return Err(format!("periodic[{k}] is set but the setup is {}-D", s.dim));
            }
        }
    }
    if sc.membrane_boundary == MembraneBoundary::Mirror {
        match &s.mesh {
            None => return Err("scheme.membrane_boundary = Mirror needs mesh (none given)".into()),
            Some(m) => m.validate().map_err(|e| format!("mesh: {e}"))?,
        }
        if s.dim != 3 {
            return Err("scheme.membrane_boundary = Mirror needs dim = 3".into());
        }
    }
    for &t in &s.tracked {
        if t as usize >= s.particles.len() {
            return Err(format!(
                "tracked particle {t} is out of range 0..{}",
                s.particles.len() - 1
            ));
        }
    }
    if !(s.dt > 0.0 && s.dt.is_finite()) {
        return Err(format!("dt = {} must be > 0", s.dt));
    }
    if !(1..=100_000).contains(&s.max_substeps) {
        return Err(format!(
            "max_substeps = {} is out of range 1..=100000",
            s.max_substeps
        ));
    }
    if let Some(d) = &s.domain {
        if !(0..3).all(|k| d.min[k] <= d.max[k]) {
            return Err(format!("domain {:?}–{:?} is empty", d.min, d.max));
        }
        for (i, p) in s.particles.iter().enumerate() {
            if !d.contains(p.position) {
                return Err(format!(
                    "particles[{i}] at {:?} starts outside domain {:?}–{:?}",
                    p.position, d.min, d.max
                ));
            }
        }
    }
    for (i, h) in s.openings.iter().enumerate() {
        if h.axis > 2 {
            return Err(format!(
                "openings[{i}].axis = {} is out of range 0..=2",
                h.axis
            ));
        }
        if !(h.radius > 0.0 && h.radius.is_finite()) {
            return Err(format!("openings[{i}].radius = {} must be > 0", h.radius));
        }
        if !h.center.iter().all(|c| c.is_finite()) {
            return Err(format!(
                "openings[{i}].center = {:?} must be finite",
                h.center
            ));
        }
    }
    Ok(())
}
