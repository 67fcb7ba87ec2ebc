//! Initial particle lattices and the fixed wall particles of a rectangular tank (docs/physics.md, "Tank walls", "The reference scene").

/// Cell centres of an `n[0] × n[1] × n[2]` cubic lattice of spacing `dx` whose first cell
/// starts at `min`: x = min + (i + ½) dx, x fastest, then y, then z.
///
/// For a 1-D or 2-D setup pass n = 1 on the unused axes; that coordinate is then
/// `min + dx/2`, so pass `min = −dx/2` there to get the 0 the solver expects.
pub fn cubic_lattice(min: [f64; 3], n: [usize; 3], dx: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                out.push([
                    min[0] + (i as f64 + 0.5) * dx,
                    min[1] + (j as f64 + 0.5) * dx,
                    min[2] + (k as f64 + 0.5) * dx,
                ]);
            }
        }
    }
    out
}

/// One fixed wall particle site.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSite {
    pub position: [f64; 3],
    /// Unit normal into the fluid (edges and corners: normalised sum of the faces' normals).
    pub normal: [f64; 3],
    /// 1 next to the fluid, then 2, 3, …
    pub layer: u8,
}

/// A circular opening in one face of the box (the tank's outlet).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallHole {
    /// Axis normal to the face (0, 1, 2).
    pub axis: usize,
    /// The face at max (true) or at min (false) of that axis.
    pub positive_side: bool,
    /// Centre in the face: the other two coordinates in increasing axis order.
    pub center: [f64; 2],
    pub radius: f64,
    /// The opening as the wall guard sees it, when it is not the circle: a polygon in the face's
    /// coordinates (the ring of the tube's mesh glued on the outlet, whose chords lie inside the
    /// circle: between them and the circle gas would leave the tank outside the tube). Empty: the
    /// circle. Wall particles are removed inside the circle either way.
    pub polygon: Vec<[f64; 2]>,
}

/// Wall particles around the box [min, max] whose inner surfaces are the box faces: `layers`
/// layers at depths (k − ½) dx, k = 1..=layers, on the lattice that continues the fluid lattice
/// of [`cubic_lattice`] (edges and corners filled). An axis with max ≤ min is degenerate (a
/// lower-dimensional setup): it gets no walls and its coordinate is min. Sites of a face with a
/// [`WallHole`] whose in-face distance from the hole's centre is below its radius are removed
/// in all layers. The box edge should be a multiple of dx (the count per axis is rounded).
pub fn box_walls(
    min: [f64; 3],
    max: [f64; 3],
    dx: f64,
    layers: u32,
    holes: &[WallHole],
) -> Vec<WallSite> {
    let l = layers as i64;
    let mut range = [(0i64, 0i64); 3];
    let mut cells = [0i64; 3];
    let mut active = [false; 3];
    for k in 0..3 {
        if max[k] > min[k] {
            active[k] = true;
            cells[k] = ((max[k] - min[k]) / dx).round().max(1.0) as i64;
            range[k] = (-l, cells[k] + l - 1);
        }
    }
    let coord = |k: usize, i: i64| -> f64 {
        if active[k] {
            min[k] + (i as f64 + 0.5) * dx
        } else {
            min[k]
        }
    };
    let mut out = Vec::new();
    for iz in range[2].0..=range[2].1 {
        for iy in range[1].0..=range[1].1 {
            for ix in range[0].0..=range[0].1 {
                let idx = [ix, iy, iz];
                let mut depth = 0i64;
                let mut normal = [0.0f64; 3];
                // side[k]: −1 below min, +1 above max, 0 inside.
                let mut side = [0i64; 3];
                for k in 0..3 {
                    if !active[k] {
                        continue;
                    }
                    if idx[k] < 0 {
                        depth = depth.max(-idx[k]);
                        normal[k] = 1.0;
                        side[k] = -1;
                    } else if idx[k] >= cells[k] {
                        depth = depth.max(idx[k] - cells[k] + 1);
                        normal[k] = -1.0;
                        side[k] = 1;
                    }
                }
                if depth == 0 {
                    continue;
                }
                let p = [coord(0, ix), coord(1, iy), coord(2, iz)];
                let in_hole = holes.iter().any(|h| {
                    let want = if h.positive_side { 1 } else { -1 };
                    if h.axis > 2 || side[h.axis] != want {
                        return false;
                    }
                    let others: Vec<usize> = (0..3).filter(|&k| k != h.axis).collect();
                    let d0 = p[others[0]] - h.center[0];
                    let d1 = p[others[1]] - h.center[1];
                    (d0 * d0 + d1 * d1).sqrt() < h.radius
                });
                if in_hole {
                    continue;
                }
                let nn = normal.iter().map(|x| x * x).sum::<f64>().sqrt();
                out.push(WallSite {
                    position: p,
                    normal: normal.map(|x| x / nn),
                    layer: depth as u8,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_tank_has_1512_wall_particles_in_three_layers() {
        let dx = 4.501e-3;
        let a = 6.0 * dx;
        let w = box_walls([0.0; 3], [a; 3], dx, 3, &[]);
        // (6 + 6)³ − 6³ = 1512.
        assert_eq!(w.len(), 1512);
        for layer in 1..=3u8 {
            let n = w.iter().filter(|s| s.layer == layer).count();
            let side = 6 + 2 * layer as usize;
            assert_eq!(n, side.pow(3) - (side - 2).pow(3));
        }
        let f = cubic_lattice([0.0; 3], [6, 6, 6], dx);
        assert_eq!(f.len(), 216);
        // Every wall site is on the continued lattice and its normal is a unit vector.
        for s in &w {
            for k in 0..3 {
                let i = s.position[k] / dx - 0.5;
                assert!((i - i.round()).abs() < 1e-9);
            }
            let n: f64 = s.normal.iter().map(|x| x * x).sum();
            assert!((n - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn hole_removes_the_outlet_in_all_layers() {
        let dx = 1.0;
        let w = box_walls([-3.0, -3.0, -6.0], [3.0, 3.0, 0.0], dx, 3, &[]);
        let hole = WallHole {
            axis: 2,
            positive_side: true,
            center: [0.0, 0.0],
            radius: 1.5,
            polygon: Vec::new(),
        };
        let wh = box_walls([-3.0, -3.0, -6.0], [3.0, 3.0, 0.0], dx, 3, &[hole]);
        // The 4 sites at (±0.5, ±0.5) and 8 at distance √2.5 ≈ 1.58 > 1.5? no: (±0.5, ±1.5) is
        // 1.58, outside; so 4 sites per layer are removed.
        assert_eq!(w.len() - wh.len(), 12);
        assert!(wh
            .iter()
            .all(|s| !(s.position[2] > 0.0 && s.position[0].hypot(s.position[1]) < 1.5)));
    }
}
