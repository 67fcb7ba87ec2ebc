//! Packing of [`StepInput`] and [`StateReport`] into the `[[f64; 3]]` slice payloads and their
//! headers, and the consistency checks on receipt (layouts documented in [`crate::wire`]).
//!
//! Ids travel as raw `u32` bits, six per `[f64; 3]` element (a plain memcpy both ways; no
//! float operation touches them, so any bit pattern survives).

use crate::geometry::Aabb;
use crate::participant::{StateReport, StepInput};
use crate::wire::{StateHeader, StepHeader};
use std::mem::MaybeUninit;

/// Ids per slice element: a `[f64; 3]` holds the bits of six `u32`.
const IDS_PER_ELEMENT: usize = 6;

/// Elements needed for `n` ids packed six per element.
pub(crate) fn id_elements(n: usize) -> usize {
    n.div_ceil(IDS_PER_ELEMENT)
}

/// Slice length of a step sample.
pub(crate) fn step_len(input: &StepInput) -> usize {
    input.forces.len()
        + input.mesh_positions.len()
        + 2 * input.set_ids.len()
        + input.set_ids.len().div_ceil(3)
        + id_elements(input.force_ids.len())
        + id_elements(input.set_ids.len())
}

/// Slice length of a state sample.
pub(crate) fn state_len(report: &StateReport) -> usize {
    2 * report.positions.len() + id_elements(report.ids.len())
}

fn write_points(dst: &mut [MaybeUninit<[f64; 3]>], src: &[[f64; 3]]) {
    assert_eq!(dst.len(), src.len());
    // SAFETY: same length, MaybeUninit<T> has the layout of T, the regions cannot overlap
    // (one is shared memory loaned to us, the other a Vec). A plain memcpy.
    unsafe {
        std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<[f64; 3]>(), src.len());
    }
}

fn write_ids(dst: &mut [MaybeUninit<[f64; 3]>], ids: &[u32]) {
    assert_eq!(dst.len(), id_elements(ids.len()));
    let bytes = std::mem::size_of_val(dst);
    let base = dst.as_mut_ptr().cast::<u8>();
    // SAFETY: `dst` has room for `bytes` ≥ 4·ids.len() bytes; the ids are copied as raw bits
    // and the padding is zeroed, so every byte of `dst` is initialised. No float operation
    // ever touches these elements, so their bit patterns survive unchanged.
    unsafe {
        std::ptr::copy_nonoverlapping(ids.as_ptr().cast::<u8>(), base, 4 * ids.len());
        std::ptr::write_bytes(base.add(4 * ids.len()), 0, bytes - 4 * ids.len());
    }
}

fn read_ids(src: &[[f64; 3]], n: usize, out: &mut Vec<u32>) -> Result<(), String> {
    out.clear();
    if src.len() != id_elements(n) {
        return Err(format!(
            "{n} ids announced, {} elements hold them",
            src.len()
        ));
    }
    out.reserve(n);
    // SAFETY: `src` holds at least 4·n bytes (checked above); `out` has capacity n.
    unsafe {
        std::ptr::copy_nonoverlapping(
            src.as_ptr().cast::<u8>(),
            out.as_mut_ptr().cast::<u8>(),
            4 * n,
        );
        out.set_len(n);
    }
    Ok(())
}

/// Fills a step header and its (uninitialised) slice of length [`step_len`].
pub(crate) fn write_step(
    input: &StepInput,
    run_id: u64,
    header: &mut StepHeader,
    slice: &mut [MaybeUninit<[f64; 3]>],
) {
    let (nf, nm, ns) = (
        input.forces.len(),
        input.mesh_positions.len(),
        input.set_ids.len(),
    );
    *header = StepHeader {
        run_id,
        step: input.step,
        time: input.time,
        dt: input.dt,
        flags: input.flags,
        has_report_box: input.report_box.is_some() as u32,
        report_box_min: input.report_box.map_or([0.0; 3], |b| b.min),
        report_box_max: input.report_box.map_or([0.0; 3], |b| b.max),
        n_forces: nf as u64,
        n_ids: input.force_ids.len() as u64,
        n_mesh: nm as u64,
        n_set: ns as u64,
    };
    let (a, b, h) = (nf + nm, nf + nm + ns, nf + nm + 2 * ns);
    let c = h + ns.div_ceil(3);
    let d = c + id_elements(input.force_ids.len());
    write_points(&mut slice[..nf], &input.forces);
    write_points(&mut slice[nf..a], &input.mesh_positions);
    write_points(&mut slice[a..b], &input.set_positions);
    write_points(&mut slice[b..h], &input.set_velocities);
    for (k, e) in slice[h..c].iter_mut().enumerate() {
        let at = |j: usize| input.set_heat.get(3 * k + j).copied().unwrap_or(0.0);
        e.write([at(0), at(1), at(2)]);
    }
    write_ids(&mut slice[c..d], &input.force_ids);
    write_ids(&mut slice[d..], &input.set_ids);
}

/// Decodes a step sample into `out` (buffers reused). Checks that the slice length matches
/// the header's counts.
pub(crate) fn read_step(
    header: &StepHeader,
    slice: &[[f64; 3]],
    out: &mut StepInput,
) -> Result<(), String> {
    let (nf, nm, ni, ns) = (
        header.n_forces as usize,
        header.n_mesh as usize,
        header.n_ids as usize,
        header.n_set as usize,
    );
    let expected = ns
        .checked_mul(2)
        .and_then(|v| v.checked_add(ns.div_ceil(3)))
        .and_then(|v| v.checked_add(nf))
        .and_then(|v| v.checked_add(nm))
        .and_then(|v| v.checked_add(id_elements(ni)))
        .and_then(|v| v.checked_add(id_elements(ns)))
        .ok_or_else(|| "step header counts overflow".to_string())?;
    if slice.len() != expected {
        return Err(format!(
            "step sample holds {} elements, its header announces {nf} forces + {nm} mesh \
             positions + {ns} set states (position, velocity, heat) + {ni} force ids + {ns} set ids \
             = {expected}",
            slice.len()
        ));
    }
    if header.has_report_box > 1 {
        return Err(format!(
            "has_report_box is {}, expected 0 or 1",
            header.has_report_box
        ));
    }
    out.step = header.step;
    out.time = header.time;
    out.dt = header.dt;
    out.flags = header.flags;
    out.report_box = (header.has_report_box == 1).then_some(Aabb {
        min: header.report_box_min,
        max: header.report_box_max,
    });
    out.forces.clear();
    out.forces.extend_from_slice(&slice[..nf]);
    let (a, b, h) = (nf + nm, nf + nm + ns, nf + nm + 2 * ns);
    let c = h + ns.div_ceil(3);
    let d = c + id_elements(ni);
    out.mesh_positions.clear();
    out.mesh_positions.extend_from_slice(&slice[nf..a]);
    out.set_positions.clear();
    out.set_positions.extend_from_slice(&slice[a..b]);
    out.set_velocities.clear();
    out.set_velocities.extend_from_slice(&slice[b..h]);
    out.set_heat.clear();
    out.set_heat.extend(slice[h..c].iter().flatten().take(ns));
    read_ids(&slice[c..d], ni, &mut out.force_ids)?;
    read_ids(&slice[d..], ns, &mut out.set_ids)
}

/// Fills a state header and its slice of length [`state_len`]. The caller checked
/// [`check_report`].
pub(crate) fn write_state(
    report: &StateReport,
    run_id: u64,
    header: &mut StateHeader,
    slice: &mut [MaybeUninit<[f64; 3]>],
) {
    let n = report.positions.len();
    *header = StateHeader {
        run_id,
        step: report.step,
        time: report.time,
        n_points: n as u64,
        n_ids: report.ids.len() as u64,
        compute_seconds: report.compute_seconds,
        diagnostics: report.diagnostics,
    };
    write_points(&mut slice[..n], &report.positions);
    write_points(&mut slice[n..2 * n], &report.velocities);
    write_ids(&mut slice[2 * n..], &report.ids);
}

/// Consistency of a report before it is sent: one velocity per position and either no ids or
/// one per position.
pub(crate) fn check_report(report: &StateReport) -> Result<(), String> {
    let n = report.positions.len();
    if report.velocities.len() != n {
        return Err(format!(
            "report has {n} positions but {} velocities",
            report.velocities.len()
        ));
    }
    if !report.ids.is_empty() && report.ids.len() != n {
        return Err(format!(
            "report has {n} positions but {} ids (expected none or one per position)",
            report.ids.len()
        ));
    }
    Ok(())
}

/// Decodes a state sample into `out` (buffers reused), checking the lengths.
pub(crate) fn read_state(
    header: &StateHeader,
    slice: &[[f64; 3]],
    out: &mut StateReport,
) -> Result<(), String> {
    let (n, ni) = (header.n_points as usize, header.n_ids as usize);
    if ni != 0 && ni != n {
        return Err(format!(
            "state announces {n} points but {ni} ids (expected none or one per point)"
        ));
    }
    let expected = n
        .checked_mul(2)
        .and_then(|v| v.checked_add(id_elements(ni)))
        .ok_or_else(|| "state header counts overflow".to_string())?;
    if slice.len() != expected {
        return Err(format!(
            "state sample holds {} elements, its header announces {n} positions + {n} \
             velocities + {ni} ids = {expected}",
            slice.len()
        ));
    }
    out.step = header.step;
    out.time = header.time;
    out.diagnostics = header.diagnostics;
    out.compute_seconds = header.compute_seconds;
    out.positions.clear();
    out.positions.extend_from_slice(&slice[..n]);
    out.velocities.clear();
    out.velocities.extend_from_slice(&slice[n..2 * n]);
    read_ids(&slice[2 * n..], ni, &mut out.ids)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn init(v: Vec<MaybeUninit<[f64; 3]>>) -> Vec<[f64; 3]> {
        v.into_iter().map(|e| unsafe { e.assume_init() }).collect()
    }

    #[test]
    fn step_round_trip_keeps_every_bit() {
        let input = StepInput {
            step: 7,
            time: 0.7,
            dt: 0.1,
            flags: 3,
            forces: vec![[1.0, -0.0, f64::MIN_POSITIVE], [3.5, 1e300, -2.25]],
            force_ids: vec![4, 0, u32::MAX, 17],
            mesh_positions: vec![[0.1, 0.2, 0.3]],
            set_ids: vec![3, 9, 1, 2, 5, 6, 7],
            set_positions: vec![
                [0.5; 3],
                [-1.5, 2.0, 1e-300],
                [1.0; 3],
                [2.0; 3],
                [3.0; 3],
                [4.0; 3],
                [5.0; 3],
            ],
            set_velocities: vec![
                [7.0; 3],
                [-0.0, 1.0, 2.0],
                [1.0; 3],
                [2.0; 3],
                [3.0; 3],
                [4.0; 3],
                [-5.0; 3],
            ],
            set_heat: vec![0.5, 0.0, -0.0, 1e-300, 2.0, 3.0, 4.0],
            report_box: Some(Aabb {
                min: [-1.0; 3],
                max: [2.0; 3],
            }),
        };
        let mut header = StepHeader::default();
        let mut slice = vec![MaybeUninit::uninit(); step_len(&input)];
        write_step(&input, 9, &mut header, &mut slice);
        let slice = init(slice);
        let mut back = StepInput::default();
        read_step(&header, &slice, &mut back).unwrap();
        assert_eq!(header.run_id, 9);
        assert_eq!(back, input);
        assert!(read_step(&header, &slice[1..], &mut back).is_err());
    }

    #[test]
    fn state_lengths_are_checked() {
        let report = StateReport {
            step: 3,
            time: 0.3,
            positions: vec![[1.0; 3], [2.0; 3]],
            velocities: vec![[0.5; 3], [0.25; 3]],
            ids: vec![10, 11],
            diagnostics: Default::default(),
            compute_seconds: 0.125,
        };
        check_report(&report).unwrap();
        let mut header = StateHeader::default();
        let mut slice = vec![MaybeUninit::uninit(); state_len(&report)];
        write_state(&report, 1, &mut header, &mut slice);
        let slice = init(slice);
        let mut back = StateReport::default();
        read_state(&header, &slice, &mut back).unwrap();
        assert_eq!(back, report);
        let mut bad = header;
        bad.n_ids = 1;
        assert!(read_state(&bad, &slice, &mut back).is_err());
        let mut short = report.clone();
        short.velocities.pop();
        assert!(check_report(&short).is_err());
    }
}
