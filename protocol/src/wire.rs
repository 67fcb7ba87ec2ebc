//! Zero-copy headers of the per-step samples. Payloads are `[[f64; 3]]` slices; these headers
//! say what the slice holds. Every sample carries run id, step index and time, checked on receipt.

use crate::participant::Diagnostics;
use iceoryx2::prelude::*;

/// Header of a coupler → participant step sample ([`crate::participant::StepInput`]).
///
/// Slice layout: `n_forces` forces, then `n_mesh` mesh positions, then `n_set` set positions,
/// `n_set` set velocities and `ceil(n_set / 3)` elements holding the set heats (three per
/// element, zero padded), then `ceil(n_ids / 6)` elements carrying the force ids and
/// `ceil(n_set / 6)` carrying the set ids, as raw `u32` bits (six per element, native byte
/// order, zero padded).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct StepHeader {
    pub run_id: u64,
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub flags: u32,
    pub has_report_box: u32,
    pub report_box_min: [f64; 3],
    pub report_box_max: [f64; 3],
    pub n_forces: u64,
    pub n_ids: u64,
    pub n_mesh: u64,
    pub n_set: u64,
}

/// Header of a participant → coupler state sample ([`crate::participant::StateReport`]).
///
/// Slice layout: `n_points` positions, `n_points` velocities, then `ceil(n_ids / 6)` elements
/// carrying the ids as raw `u32` bits (six per element, native byte order, zero padded).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct StateHeader {
    pub run_id: u64,
    pub step: u64,
    pub time: f64,
    pub n_points: u64,
    pub n_ids: u64,
    /// Seconds the participant spent on this state (advance + report), measured by the SDK.
    pub compute_seconds: f64,
    pub diagnostics: Diagnostics,
}

/// Header of a control sample (bincode bytes of [`crate::messages`]).
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
pub struct ControlHeader {
    pub run_id: u64,
    pub sequence: u64,
}
