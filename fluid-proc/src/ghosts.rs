//! Image particles: periodic copies near the faces of a periodic box, and mirror particles
//! reflected across the membrane triangles (the optional membrane-side boundary treatment).
//!
//! A ghost carries a position, a velocity and the index of the fluid particle it copies; its
//! mass, density, pressure and smoothing length are those of the source. Ghosts act on fluid
//! particles (density and force sums) but are not integrated. Buffers grow but are reused.

use crate::grid::Grid;
use crate::physics::Physics;
use crate::state::Stage;

#[derive(Debug, Clone, Copy, Default)]
pub struct Ghost {
    pub x: [f64; 3],
    pub v: [f64; 3],
    pub src: u32,
}

/// Appends periodic images of every particle within `margin` of a periodic face (corners by
/// repeated imaging of the images, axis by axis). Ghosts already in `out` (mirror particles)
/// are imaged too.
pub fn periodic_images(phys: &Physics, stage: &Stage, margin: f64, out: &mut Vec<Ghost>) {
    let first = 0;
    for axis in 0..3 {
        let Some((lo, hi)) = phys.periodic[axis] else {
            continue;
        };
        let len = hi - lo;
        let existing = out.len();
        for i in 0..stage.len() {
            image(
                stage.x[i], stage.v[i], i as u32, axis, lo, hi, len, margin, out,
            );
        }
        for g in first..existing {
            let gh = out[g];
            image(gh.x, gh.v, gh.src, axis, lo, hi, len, margin, out);
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn image(
    x: [f64; 3],
    v: [f64; 3],
    src: u32,
    axis: usize,
    lo: f64,
    hi: f64,
    len: f64,
    margin: f64,
    out: &mut Vec<Ghost>,
) {
    if x[axis] - lo < margin {
        let mut y = x;
        y[axis] += len;
        out.push(Ghost { x: y, v, src });
    }
    if hi - x[axis] < margin {
        let mut y = x;
        y[axis] -= len;
        out.push(Ghost { x: y, v, src });
    }
}

/// Scratch of the mirror search.
#[derive(Debug, Default, Clone)]
pub struct MirrorScratch {
    /// Per fluid particle: smallest gap to a triangle whose plane it projects into, and that
    /// triangle's unit normal and a point on it.
    best: Vec<(f64, [f64; 3], [f64; 3])>,
}

/// Appends mirror particles: each fluid particle on the gas side of a membrane triangle, closer
/// to it than its kernel support and projecting inside it, is reflected across the nearest such
/// triangle, x_g = x − 2 g ζ, with v_g = v − 2 (v·ζ) ζ (the film taken as locally at rest, slip).
pub fn mirror_images(
    phys: &Physics,
    stage: &Stage,
    fluid_grid: &Grid,
    nodes: &[[f64; 3]],
    scratch: &mut MirrorScratch,
    out: &mut Vec<Ghost>,
) {
    let n = stage.len();
    scratch.best.clear();
    scratch.best.resize(n, (f64::INFINITY, [0.0; 3], [0.0; 3]));
    let hmax = stage.h.iter().cloned().fold(0.0, f64::max);
    let reach = crate::kernel::SUPPORT * hmax;
    for t in &phys.triangles {
        let a = nodes[t[0] as usize];
        let b = nodes[t[1] as usize];
        let c = nodes[t[2] as usize];
        let ab = sub(b, a);
        let ac = sub(c, a);
        let nrm = cross(ab, ac);
        let len = dot(nrm, nrm).sqrt();
        if len <= 0.0 {
            continue;
        }
        let z = [nrm[0] / len, nrm[1] / len, nrm[2] / len];
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..3 {
            lo[k] = a[k].min(b[k]).min(c[k]) - reach;
            hi[k] = a[k].max(b[k]).max(c[k]) + reach;
        }
        fluid_grid.for_each_row_in_box(lo, hi, |range| {
            for slot in range {
                let i = fluid_grid.order[slot] as usize;
                let x = stage.x[i];
                let g = dot(sub(x, a), z);
                if g <= 0.0 || g >= crate::kernel::SUPPORT * stage.h[i] || g >= scratch.best[i].0 {
                    continue;
                }
                // Projection inside the triangle: same side of all three edges.
                let p = [x[0] - g * z[0], x[1] - g * z[1], x[2] - g * z[2]];
                let s1 = dot(cross(sub(b, a), sub(p, a)), z);
                let s2 = dot(cross(sub(c, b), sub(p, b)), z);
                let s3 = dot(cross(sub(a, c), sub(p, c)), z);
                if s1 >= 0.0 && s2 >= 0.0 && s3 >= 0.0 {
                    scratch.best[i] = (g, z, a);
                }
            }
        });
    }
    for i in 0..n {
        let (g, z, _) = scratch.best[i];
        if g.is_finite() {
            let x = stage.x[i];
            let v = stage.v[i];
            let vn = dot(v, z);
            out.push(Ghost {
                x: [
                    x[0] - 2.0 * g * z[0],
                    x[1] - 2.0 * g * z[1],
                    x[2] - 2.0 * g * z[2],
                ],
                v: [
                    v[0] - 2.0 * vn * z[0],
                    v[1] - 2.0 * vn * z[1],
                    v[2] - 2.0 * vn * z[2],
                ],
                src: i as u32,
            });
        }
    }
}

#[inline(always)]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline(always)]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
