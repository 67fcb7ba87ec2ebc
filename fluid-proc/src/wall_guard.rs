//! No-penetration guard of the fixed box walls: elastic reflection of a particle that crosses a
//! wall surface during a sub-step.
//!
//! Wall particles act on the gas only through pressure forces, extrapolated from the fluid
//! (docs/physics.md, "Tank walls"). A single fast particle (e.g. one thrown back from the membrane by the jet) meets a
//! wall whose extrapolated pressure is its own, low one, and the repulsion over the 2h of wall
//! support is too weak to stop it: it passes through the layers and leaves the domain. The
//! slip wall is impermeable, so the guard enforces that directly: when a particle ends a
//! sub-step behind a wall surface it was in front of at the start, and the crossing point lies
//! on the wall (not in a hole such as the outlet), it is mirrored back across the surface and
//! its normal velocity reversed,
//!
//! ```text
//! d ← −d,   v·n ← −v·n       (d = (x − x_s)·n the signed distance, n into the fluid)
//! ```
//!
//! which keeps its kinetic energy and tangential velocity (an elastic, frictionless wall, the
//! slip condition); the wall takes the momentum 2 m (v·n) n, as a fixed wall does. Every
//! reflection is counted (`RunState::wall_reflections`): a healthy run has few or none.
//!
//! The surfaces are derived from the wall particles: every first-layer site with an
//! axis-aligned normal n (a face site, not an edge or corner) stands for a square tile of side
//! dx of the surface at x_w + n dx/2 (the first layer lies dx/2 behind the surface, see
//! [`crate::geometry::box_walls`]). Sites removed for a hole leave the hole's tiles open, and
//! the half of every wall tile facing an open tile is open too: the staircase of open tiles
//! lies partly inside a circular outlet (the paper's outlet of radius 10 mm on a 4.5 mm lattice
//! opens the square ±9 mm), and reflecting gas that flows out through the true outlet would
//! block it; the grown hole (±11.25 mm) contains the outlet. That staircase also reaches beyond
//! the outlet's rim, where a tube glued to the rim leaves gas outside the film, so a setup that
//! knows its openings exactly (`FluidSetup::openings`, the coupler's tank) gets those instead: a
//! face with an exact opening is open only inside its circle. Tiles are extended by one cell
//! beyond a face's border, so that a particle leaving through an edge or a corner is caught by
//! one of the faces.

use crate::setup::WallParticle;

/// An exact opening of a face, in the face's coordinates.
#[derive(Debug, Clone, PartialEq)]
enum Opening {
    Circle([f64; 2], f64),
    /// Vertices in order around it.
    Polygon(Vec<[f64; 2]>),
}

impl Opening {
    /// Whether `p` lies inside (even–odd rule for the polygon).
    fn contains(&self, p: [f64; 2]) -> bool {
        match self {
            Opening::Circle(c, r) => {
                let (a, b) = (p[0] - c[0], p[1] - c[1]);
                a * a + b * b < r * r
            }
            Opening::Polygon(v) => {
                let mut inside = false;
                let mut j = v.len() - 1;
                for i in 0..v.len() {
                    let (a, b) = (v[i], v[j]);
                    if (a[1] > p[1]) != (b[1] > p[1])
                        && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
                    {
                        inside = !inside;
                    }
                    j = i;
                }
                inside
            }
        }
    }
}

/// One planar face of the walls: the tiles of its first-layer sites.
#[derive(Debug, Clone, PartialEq)]
struct Face {
    /// Axis of the normal and its sign (n = sign · e_axis, into the fluid).
    axis: usize,
    sign: f64,
    /// Surface coordinate along `axis` [m].
    plane: f64,
    /// The two in-plane axes.
    u: [usize; 2],
    /// Coordinates of the first tile centre, tile spacing (0: a degenerate axis), tile counts.
    origin: [f64; 2],
    spacing: [f64; 2],
    cells: [usize; 2],
    /// Whether tile (i, j) is wall (index i + cells[0] j).
    covered: Vec<bool>,
    /// Exact openings of this face (in `u` coordinates): circles (centre, radius) or polygons;
    /// when given, they and not the missing tiles decide where the face is open.
    openings: Vec<Opening>,
}

impl Face {
    /// Whether the in-plane point lies within the face's tiles, extended by one tile beyond
    /// its border (as [`Face::covers`] does).
    fn within(&self, p: [f64; 2]) -> bool {
        (0..2).all(|k| {
            if self.spacing[k] == 0.0 {
                return true;
            }
            let i = ((p[k] - self.origin[k]) / self.spacing[k]).round();
            (-1.0..=self.cells[k] as f64).contains(&i)
        })
    }

    /// Whether the in-plane point `p` (coordinates along `u`) lies on the wall: on a covered
    /// tile, and not in the half of it that faces an open (hole) neighbour tile.
    fn covers(&self, p: [f64; 2]) -> bool {
        if !self.openings.is_empty() {
            return self.within(p) && !self.openings.iter().any(|o| o.contains(p));
        }
        let mut idx = [0usize; 2];
        let mut frac = [0.0; 2];
        for k in 0..2 {
            if self.spacing[k] == 0.0 {
                continue;
            }
            let r = (p[k] - self.origin[k]) / self.spacing[k];
            let i = r.round();
            let last = self.cells[k] as f64 - 1.0;
            if !(-1.0..=last + 1.0).contains(&i) {
                return false;
            }
            frac[k] = r - i;
            idx[k] = i.clamp(0.0, last) as usize;
        }
        let tile = |i: usize, j: usize| self.covered[i + self.cells[0] * j];
        if !tile(idx[0], idx[1]) {
            return false;
        }
        // The hole's rim: a tile half next to an open tile is open (the hole as the wall
        // particles resolve it is the open tiles grown by dx/2, which contains a circular
        // outlet whose removed sites made the open tiles).
        for k in 0..2 {
            let toward = if frac[k] < 0.0 {
                idx[k].checked_sub(1)
            } else if frac[k] > 0.0 && idx[k] + 1 < self.cells[k] {
                Some(idx[k] + 1)
            } else {
                None
            };
            if let Some(n) = toward {
                let (i, j) = if k == 0 { (n, idx[1]) } else { (idx[0], n) };
                if !tile(i, j) {
                    return false;
                }
            }
        }
        true
    }
}

/// The wall faces of a setup (empty: no walls, the guard does nothing).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WallGuard {
    faces: Vec<Face>,
}

/// Relative tolerance for "same coordinate" when grouping sites into faces and lattices.
const SAME: f64 = 1e-9;

/// Smallest positive gap between sorted values (0 if all are equal).
fn spacing_of(sorted: &[f64], scale: f64) -> f64 {
    let mut s = f64::INFINITY;
    for w in sorted.windows(2) {
        let d = w[1] - w[0];
        if d > SAME * scale && d < s {
            s = d;
        }
    }
    if s.is_finite() {
        s
    } else {
        0.0
    }
}

impl WallGuard {
    /// Builds the faces from the wall particles (face sites of layers 1 and 2); a face with an
    /// exact opening in `openings` is open only inside it (the outlet of radius R is open for
    /// r < R, not on the staircase of tiles its removed sites leave, which reaches beyond R:
    /// gas crossing there would be outside the tube glued to the outlet's rim).
    pub fn new(walls: &[WallParticle], openings: &[crate::geometry::WallHole]) -> WallGuard {
        let scale = walls
            .iter()
            .flat_map(|w| w.position)
            .fold(0.0f64, |a, c| a.max(c.abs()))
            .max(f64::MIN_POSITIVE);
        let face_axis = |n: [f64; 3]| -> Option<(usize, f64)> {
            let nz: Vec<usize> = (0..3).filter(|&k| n[k] != 0.0).collect();
            (nz.len() == 1).then(|| (nz[0], n[nz[0]].signum()))
        };
        // (axis, sign as ±1, layer-1 coordinate, site index), sorted so faces are contiguous.
        let mut sites: Vec<(usize, i8, f64, usize)> = walls
            .iter()
            .enumerate()
            .filter(|(_, w)| w.layer == 1)
            .filter_map(|(i, w)| face_axis(w.normal).map(|(a, s)| (a, s as i8, w.position[a], i)))
            .collect();
        sites.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2)));
        let mut faces = Vec::new();
        let mut start = 0;
        while start < sites.len() {
            let (axis, sign, c1, _) = sites[start];
            let mut end = start + 1;
            while end < sites.len()
                && (sites[end].0, sites[end].1) == (axis, sign)
                && (sites[end].2 - c1).abs() <= SAME * scale
            {
                end += 1;
            }
            let members = &sites[start..end];
            start = end;
            let u = match axis {
                0 => [1, 2],
                1 => [0, 2],
                _ => [0, 1],
            };
            let mut origin = [0.0; 2];
            let mut spacing = [0.0; 2];
            let mut cells = [1usize; 2];
            for k in 0..2 {
                let mut c: Vec<f64> = members.iter().map(|m| walls[m.3].position[u[k]]).collect();
                c.sort_by(f64::total_cmp);
                origin[k] = c[0];
                spacing[k] = spacing_of(&c, scale);
                if spacing[k] > 0.0 {
                    cells[k] = ((c[c.len() - 1] - c[0]) / spacing[k]).round() as usize + 1;
                }
            }
            // Depth spacing: layer 2 of the same face if present, else the in-plane spacing.
            let s = sign as f64;
            let layer2 = walls
                .iter()
                .filter(|w| w.layer == 2 && face_axis(w.normal) == Some((axis, s)))
                .map(|w| (w.position[axis] - c1).abs())
                .filter(|d| *d > SAME * scale)
                .fold(f64::INFINITY, f64::min);
            let dx = if layer2.is_finite() {
                layer2
            } else {
                spacing[0].max(spacing[1])
            };
            if dx == 0.0 {
                continue;
            }
            let mut covered = vec![false; cells[0] * cells[1]];
            for m in members {
                let p = walls[m.3].position;
                let mut idx = [0usize; 2];
                for k in 0..2 {
                    if spacing[k] > 0.0 {
                        idx[k] = ((p[u[k]] - origin[k]) / spacing[k]).round() as usize;
                    }
                }
                covered[idx[0] + cells[0] * idx[1]] = true;
            }
            let openings = openings
                .iter()
                .filter(|h| h.axis == axis && h.positive_side == (s < 0.0))
                .map(|h| {
                    if h.polygon.len() >= 3 {
                        Opening::Polygon(h.polygon.clone())
                    } else {
                        Opening::Circle(h.center, h.radius)
                    }
                })
                .collect();
            faces.push(Face {
                openings,
                axis,
                sign: s,
                plane: c1 + s * 0.5 * dx,
                u,
                origin,
                spacing,
                cells,
                covered,
            });
        }
        WallGuard { faces }
    }

    /// Number of wall faces guarded.
    pub fn faces(&self) -> usize {
        self.faces.len()
    }

    /// Reflects every particle that crossed a wall surface between `prev` and `x` (moving
    /// outward) back across it, reversing its normal velocity. Returns the number of
    /// reflections.
    pub fn apply(&self, prev: &[[f64; 3]], x: &mut [[f64; 3]], v: &mut [[f64; 3]]) -> u64 {
        let mut count = 0;
        for i in 0..x.len() {
            for f in &self.faces {
                let a = f.axis;
                let d0 = f.sign * (prev[i][a] - f.plane);
                let d1 = f.sign * (x[i][a] - f.plane);
                if !(d0 >= 0.0 && d1 < 0.0 && f.sign * v[i][a] < 0.0) {
                    continue;
                }
                let t = d0 / (d0 - d1);
                let at = |k: usize| prev[i][k] + t * (x[i][k] - prev[i][k]);
                if !f.covers([at(f.u[0]), at(f.u[1])]) {
                    continue;
                }
                x[i][a] = f.plane - f.sign * d1;
                v[i][a] = -v[i][a];
                count += 1;
            }
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{box_walls, WallHole};

    fn walls(holes: &[WallHole]) -> Vec<WallParticle> {
        box_walls([0.0; 3], [1.0; 3], 0.25, 3, holes)
            .into_iter()
            .map(|w| WallParticle {
                position: w.position,
                normal: w.normal,
                layer: w.layer,
                mass: 1.0,
                density: 1.0,
            })
            .collect()
    }

    #[test]
    fn the_faces_of_a_box_are_its_surfaces() {
        let g = WallGuard::new(&walls(&[]), &[]);
        assert_eq!(g.faces(), 6);
        for f in &g.faces {
            let expect = if f.sign > 0.0 { 0.0 } else { 1.0 };
            assert!((f.plane - expect).abs() < 1e-12, "{f:?}");
            assert_eq!(f.cells, [4, 4]);
            assert!(f.covered.iter().all(|&c| c));
        }
    }

    #[test]
    fn an_exact_opening_is_open_inside_its_circle_only() {
        let hole = WallHole {
            axis: 2,
            positive_side: true,
            center: [0.5, 0.5],
            radius: 0.3,
            polygon: Vec::new(),
        };
        let tiles = WallGuard::new(&walls(&[hole.clone()]), &[]);
        let exact = WallGuard::new(&walls(&[hole.clone()]), &[hole]);
        let v0 = [0.0, 0.0, 50.0];
        // r = 0.32 from the centre: on the open staircase of tiles, but outside the circle.
        let prev = [[0.82, 0.5, 0.98]];
        let up = [[0.82, 0.5, 1.03]];
        let (mut x, mut v) = (up, [v0]);
        assert_eq!(tiles.apply(&prev, &mut x, &mut v), 0);
        let (mut x, mut v) = (up, [v0]);
        assert_eq!(exact.apply(&prev, &mut x, &mut v), 1);
        assert!((x[0][2] - 0.97).abs() < 1e-12 && v[0][2] == -50.0);
        // r = 0.28: inside the circle, passes either way.
        let prev = [[0.78, 0.5, 0.98]];
        let (mut x, mut v) = ([[0.78, 0.5, 1.03]], [v0]);
        assert_eq!(exact.apply(&prev, &mut x, &mut v), 0);
        // The opening is on the top face only: the bottom face below it stays closed.
        let prev = [[0.5, 0.5, 0.02]];
        let (mut x, mut v) = ([[0.5, 0.5, -0.03]], [[0.0, 0.0, -50.0]]);
        assert_eq!(exact.apply(&prev, &mut x, &mut v), 1);
    }

    #[test]
    fn a_crossing_particle_is_reflected_elastically_except_in_the_hole() {
        let hole = WallHole {
            axis: 2,
            positive_side: true,
            center: [0.5, 0.5],
            radius: 0.3,
            polygon: Vec::new(),
        };
        let g = WallGuard::new(&walls(&[hole.clone()]), &[]);
        // Through the bottom face: mirrored, normal velocity reversed, speed kept.
        let prev = [[0.3, 0.6, 0.05]];
        let mut x = [[0.32, 0.6, -0.04]];
        let mut v = [[20.0, 1.0, -90.0]];
        assert_eq!(g.apply(&prev, &mut x, &mut v), 1);
        assert!((x[0][2] - 0.04).abs() < 1e-15 && x[0][0] == 0.32);
        assert_eq!(v[0], [20.0, 1.0, 90.0]);
        // Through the outlet hole in the top face: passes.
        let prev = [[0.5, 0.5, 0.98]];
        let mut x = [[0.5, 0.5, 1.03]];
        let mut v = [[0.0, 0.0, 50.0]];
        assert_eq!(g.apply(&prev, &mut x, &mut v), 0);
        assert_eq!(x[0], [0.5, 0.5, 1.03]);
        // Through the rim of the hole (the half tile next to it): passes.
        let prev = [[0.5, 0.2, 0.98]];
        let mut x = [[0.5, 0.2, 1.03]];
        assert_eq!(g.apply(&prev, &mut x, &mut v), 0);
        // Through the top face outside the hole: reflected.
        let prev = [[0.1, 0.1, 0.98]];
        let mut x = [[0.1, 0.1, 1.03]];
        assert_eq!(g.apply(&prev, &mut x, &mut v), 1);
        assert!((x[0][2] - 0.97).abs() < 1e-12 && v[0][2] == -50.0);
        // Out through a corner: caught by the faces (one reflection each).
        let prev = [[0.01, 0.99, 0.5]];
        let mut x = [[-0.02, 1.02, 0.5]];
        let mut v = [[-30.0, 30.0, 0.0]];
        assert_eq!(g.apply(&prev, &mut x, &mut v), 2);
        assert!(x[0][0] > 0.0 && x[0][1] < 1.0);
        assert_eq!(v[0], [30.0, -30.0, 0.0]);
        // A particle that started outside (e.g. in the tube above the top face) is left alone.
        let prev = [[0.1, 0.1, 1.1]];
        let mut x = [[0.1, 0.1, 1.2]];
        let mut v = [[0.0, 0.0, 10.0]];
        assert_eq!(g.apply(&prev, &mut x, &mut v), 0);
    }
}
