//! Cell list for the neighbour search (rebuilt at every evaluation, except the fixed-h pair
//! passes', kept with their pair lists while the particles stay within a skin).
//!
//! Points are binned into cubic cells of edge ≥ half the search radius and sorted by cell
//! (counting sort, stable in point order, so the layout — and hence every neighbour sum's order —
//! depends only on the positions). A query visits the 5^d cells around a point (two cells each
//! way: a box of 2.5 radii instead of 3 with radius-sized cells, fewer candidates); in x the
//! five cells are contiguous in the sorted order, so each (y, z) row is one slice. All buffers are kept
//! between builds: no allocation once the sizes have settled.

/// Cells visited each way from a point's own cell.
const REACH: i64 = 2;

/// ⌊v⌋ for finite |v| < 2⁶³ without the libm call (`f64::floor` is one on baseline x86-64):
/// truncate, then step down for a negative non-integer. Same value as `v.floor()`; NaN gives 0
/// (every caller clamps to the grid anyway).
#[inline(always)]
fn floor(v: f64) -> f64 {
    let t = v as i64 as f64;
    if t > v {
        t - 1.0
    } else {
        t
    }
}

/// Cell grid over a point set.
#[derive(Debug, Default, Clone)]
pub struct Grid {
    origin: [f64; 3],
    inv_cell: f64,
    pub cell: f64,
    /// Query radius covered by the visited cells (≥ the requested one).
    pub radius: f64,
    dims: [usize; 3],
    /// `start[c]..start[c+1]` are the sorted slots of cell c.
    start: Vec<u32>,
    /// Point index of each sorted slot.
    pub order: Vec<u32>,
    /// Sorted slot of each point.
    pub slot: Vec<u32>,
    cell_of: Vec<u32>,
    /// Per cell: the largest value given to [`Grid::set_cell_max`] (smoothing lengths).
    cell_max: Vec<f64>,
    /// The largest of `cell_max`: a query that meets it can stop.
    global_max: f64,
}

impl Grid {
    /// Bins `points` for queries of radius at least `radius` (cells of half that edge). The cell is enlarged if the box would need
    /// far more cells than points (a sparse, expanded gas).
    pub fn build(&mut self, points: &[[f64; 3]], radius: f64) {
        self.build_cells(points, 0.5 * radius)
    }

    /// Bins `points` into cells of edge at least `cell` (for [`Grid::for_each_row_within`]).
    pub fn build_cells(&mut self, points: &[[f64; 3]], cell: f64) {
        let n = points.len();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        if n == 0 {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        let mut cell = cell.max(1e-300);
        let max_cells = 8 * n + 64;
        let mut dims;
        loop {
            dims = [0usize; 3];
            let mut total = 1usize;
            for k in 0..3 {
                dims[k] = (((hi[k] - lo[k]) / cell).floor() as usize).saturating_add(1);
                total = total.saturating_mul(dims[k]);
            }
            if total <= max_cells {
                break;
            }
            cell *= 1.25;
        }
        self.origin = lo;
        self.cell = cell;
        self.radius = 2.0 * cell;
        self.inv_cell = 1.0 / cell;
        self.dims = dims;
        let total = dims[0] * dims[1] * dims[2];
        self.start.clear();
        self.start.resize(total + 1, 0);
        self.cell_of.clear();
        for p in points {
            let c = self.linear(self.coords(*p));
            self.cell_of.push(c as u32);
            self.start[c + 1] += 1;
        }
        for c in 0..total {
            self.start[c + 1] += self.start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        self.slot.clear();
        self.slot.resize(n, 0);
        // Stable fill: a running cursor per cell, reusing `start` shifted by one.
        for (i, &c) in self.cell_of.iter().enumerate() {
            let c = c as usize;
            let s = self.start[c] as usize;
            self.order[s] = i as u32;
            self.slot[i] = s as u32;
            self.start[c] += 1;
        }
        // Undo the shift: start[c] now holds the end of cell c.
        for c in (1..=total).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
    }

    #[inline(always)]
    fn coords(&self, p: [f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for k in 0..3 {
            let v = floor((p[k] - self.origin[k]) * self.inv_cell);
            c[k] = if v <= 0.0 {
                0
            } else {
                (v as usize).min(self.dims[k] - 1)
            };
        }
        c
    }

    #[inline(always)]
    fn linear(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Calls `f(slot_range)` for the cell rows around `p` (5 × 5 rows of up to 5 cells). The
    /// point may lie outside the grid (a wall particle): then only the cells within one cell of
    /// the grid's box are visited; for a point farther out nothing is visited.
    #[inline(always)]
    pub fn for_each_row(&self, p: [f64; 3], mut f: impl FnMut(std::ops::Range<usize>)) {
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for k in 0..3 {
            let v = floor((p[k] - self.origin[k]) * self.inv_cell);
            let d = self.dims[k] as f64;
            if v < -(REACH as f64) || v > d - 1.0 + REACH as f64 {
                return;
            }
            let c = v as i64; // in −REACH..=dims−1+REACH
            lo[k] = (c - REACH).max(0) as usize;
            hi[k] = ((c + REACH) as usize).min(self.dims[k] - 1);
            if lo[k] > hi[k] {
                return;
            }
        }
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let a = self.start[self.linear([lo[0], y, z])] as usize;
                let b = self.start[self.linear([hi[0], y, z]) + 1] as usize;
                if a < b {
                    f(a..b);
                }
            }
        }
    }

    /// Records per cell the largest of `values` (one per point, e.g. h).
    pub fn set_cell_max(&mut self, values: &[f64]) {
        self.cell_max.clear();
        self.cell_max.resize(self.start.len() - 1, 0.0);
        let mut g: f64 = 0.0;
        for (i, &c) in self.cell_of.iter().enumerate() {
            let m = &mut self.cell_max[c as usize];
            if values[i] > *m {
                *m = values[i];
            }
            if values[i] > g {
                g = values[i];
            }
        }
        self.global_max = g;
    }

    /// Cell index ranges (per axis) of the cells within `radius` of `p`; None if none.
    #[inline(always)]
    fn span(&self, p: [f64; 3], radius: f64) -> Option<([usize; 3], [usize; 3])> {
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for k in 0..3 {
            let a = floor((p[k] - radius - self.origin[k]) * self.inv_cell);
            let b = floor((p[k] + radius - self.origin[k]) * self.inv_cell);
            if b < 0.0 || a > (self.dims[k] - 1) as f64 {
                return None;
            }
            lo[k] = if a <= 0.0 { 0 } else { a as usize };
            hi[k] = (b as usize).min(self.dims[k] - 1);
        }
        Some((lo, hi))
    }

    /// Largest per-cell value (see [`Grid::set_cell_max`]) over the cells within `radius`.
    pub fn max_within(&self, p: [f64; 3], radius: f64) -> f64 {
        let Some((lo, hi)) = self.span(p, radius) else {
            return 0.0;
        };
        let mut m: f64 = 0.0;
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let a = self.linear([lo[0], y, z]);
                let b = self.linear([hi[0], y, z]);
                // Plain comparisons (the values are finite): no NaN handling per cell.
                for &v in &self.cell_max[a..=b] {
                    if v > m {
                        m = v;
                    }
                }
                // Nothing can exceed the global maximum (fixed h: the first occupied row).
                if m >= self.global_max {
                    return m;
                }
            }
        }
        m
    }

    /// Calls `f(slot_range)` for the cell rows within `radius` of `p` (any radius).
    #[inline(always)]
    pub fn for_each_row_within(
        &self,
        p: [f64; 3],
        radius: f64,
        mut f: impl FnMut(std::ops::Range<usize>),
    ) {
        let Some((lo, hi)) = self.span(p, radius) else {
            return;
        };
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let a = self.start[self.linear([lo[0], y, z])] as usize;
                let b = self.start[self.linear([hi[0], y, z]) + 1] as usize;
                if a < b {
                    f(a..b);
                }
            }
        }
    }

    /// Like [`Grid::for_each_row_within`] for the point in sorted slot `own`, but only the
    /// slots after it: the rows after its own (in z, then y) whole, and in its own row the
    /// slots after `own`. Visiting from every point, each pair is then met once, from the
    /// earlier slot.
    #[inline(always)]
    pub fn for_each_row_after(
        &self,
        p: [f64; 3],
        radius: f64,
        own: usize,
        mut f: impl FnMut(std::ops::Range<usize>),
    ) {
        let Some((lo, hi)) = self.span(p, radius) else {
            return;
        };
        let c = self.coords(p);
        for z in lo[2].max(c[2])..=hi[2] {
            let y0 = if z == c[2] { lo[1].max(c[1]) } else { lo[1] };
            for y in y0..=hi[1] {
                let mut a = self.start[self.linear([lo[0], y, z])] as usize;
                let b = self.start[self.linear([hi[0], y, z]) + 1] as usize;
                if z == c[2] && y == c[1] {
                    a = a.max(own + 1);
                }
                if a < b {
                    f(a..b);
                }
            }
        }
    }

    /// An upper bound of how far (in sorted slots) a query of `radius` from a point reaches
    /// past the point's own slot.
    pub fn forward_window(&self, radius: f64) -> usize {
        let total = self.start.len() - 1;
        if total == 0 {
            return 0;
        }
        let reach = (radius * self.inv_cell).ceil() as usize + 1;
        let off = reach * (1 + self.dims[0] + self.dims[0] * self.dims[1]) + 1;
        (0..total)
            .map(|c| (self.start[(c + off).min(total)] - self.start[c]) as usize)
            .max()
            .unwrap_or(0)
    }

    /// Calls `f(slot_range)` for every cell row meeting the box [lo, hi] (clamped to the grid).
    pub fn for_each_row_in_box(
        &self,
        lo: [f64; 3],
        hi: [f64; 3],
        mut f: impl FnMut(std::ops::Range<usize>),
    ) {
        let mut a = [0usize; 3];
        let mut b = [0usize; 3];
        for k in 0..3 {
            let l = floor((lo[k] - self.origin[k]) * self.inv_cell);
            let u = floor((hi[k] - self.origin[k]) * self.inv_cell);
            if u < 0.0 || l > (self.dims[k] - 1) as f64 {
                return;
            }
            a[k] = if l <= 0.0 { 0 } else { l as usize };
            b[k] = (u as usize).min(self.dims[k] - 1);
        }
        for z in a[2]..=b[2] {
            for y in a[1]..=b[1] {
                let s = self.start[self.linear([a[0], y, z])] as usize;
                let e = self.start[self.linear([b[0], y, z]) + 1] as usize;
                if s < e {
                    f(s..e);
                }
            }
        }
    }

    /// True if any point lies in the cells visited around `p` (covers the query radius).
    pub fn any_near(&self, p: [f64; 3]) -> bool {
        let mut any = false;
        self.for_each_row(p, |_| any = true);
        any
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` points uniform in the unit cube (a fixed LCG from `seed`).
    fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                [0; 3].map(|_| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (s >> 11) as f64 / (1u64 << 53) as f64
                })
            })
            .collect()
    }

    #[test]
    fn rows_after_meet_every_close_pair_once_from_the_earlier_slot() {
        let pts = random_points(400, 99);
        let mut g = Grid::default();
        let r = 0.17;
        g.build(&pts, r);
        let window = g.forward_window(r);
        let mut seen = vec![0u32; pts.len() * pts.len()];
        for (i, p) in pts.iter().enumerate() {
            let own = g.slot[i] as usize;
            g.for_each_row_after(*p, r, own, |range| {
                for t in range {
                    assert!(t > own && t - own <= window);
                    let j = g.order[t] as usize;
                    seen[i * pts.len() + j] += 1;
                }
            });
        }
        for i in 0..pts.len() {
            for j in 0..pts.len() {
                if i == j {
                    continue;
                }
                let d2: f64 = (0..3).map(|k| (pts[i][k] - pts[j][k]).powi(2)).sum();
                if d2 < r * r {
                    let (a, b) = (seen[i * pts.len() + j], seen[j * pts.len() + i]);
                    assert_eq!(a + b, 1, "pair {i} {j} met {a} + {b} times");
                    let earlier = if g.slot[i] < g.slot[j] { a } else { b };
                    assert_eq!(earlier, 1);
                }
            }
        }
    }

    #[test]
    fn rows_cover_every_point_within_one_cell() {
        let pts = random_points(500, 12345);
        let mut g = Grid::default();
        let r = 0.13;
        g.build(&pts, r);
        for (i, p) in pts.iter().enumerate() {
            let mut found = Vec::new();
            g.for_each_row(*p, |range| {
                for s in range {
                    found.push(g.order[s] as usize);
                }
            });
            for (j, q) in pts.iter().enumerate() {
                let d2: f64 = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum();
                if d2 < r * r {
                    assert!(found.contains(&j), "{i} misses {j}");
                }
            }
            assert_eq!(g.order[g.slot[i] as usize] as usize, i);
        }
    }
}
