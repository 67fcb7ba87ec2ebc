//! Uniform cell grid (broad phase) over the current mesh, rebuilt every step by a counting sort
//! into reused buffers (no allocation after warm-up). Items are element indices binned into
//! every cell their bounding box overlaps (contact candidates and the collision guard).

use protocol::geometry::Aabb;

#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    pub origin: [f64; 3],
    pub h: f64,
    inv_h: f64,
    pub dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    fill: Vec<u32>,
}

impl CellGrid {
    /// Lays the grid over `bounds` with cells of at least `h_min`, enlarged if needed so that
    /// the grid has at most `max_cells` cells.
    pub fn layout(&mut self, bounds: &Aabb, h_min: f64, max_cells: usize) {
        let ext = [0, 1, 2].map(|k| (bounds.max[k] - bounds.min[k]).max(0.0));
        let mut h = h_min.max(1e-300);
        loop {
            let n: f64 = ext.iter().map(|e| (e / h).floor() + 1.0).product();
            if n <= max_cells as f64 {
                break;
            }
            h *= 1.25;
        }
        self.origin = bounds.min;
        self.h = h;
        self.inv_h = 1.0 / h;
        self.dims = ext.map(|e| (e / h).floor() as usize + 1);
    }

    pub fn n_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    #[inline]
    pub fn linear(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Cell coordinates of `p` (may lie outside the grid). Truncation instead of `floor`: it
    /// differs only for points less than one cell below the origin, which the padded grid
    /// treats alike (clamped to the first cell).
    #[inline]
    pub fn coords(&self, p: [f64; 3]) -> [i64; 3] {
        [
            ((p[0] - self.origin[0]) * self.inv_h) as i64,
            ((p[1] - self.origin[1]) * self.inv_h) as i64,
            ((p[2] - self.origin[2]) * self.inv_h) as i64,
        ]
    }

    #[inline]
    pub fn inside(&self, c: [i64; 3]) -> bool {
        (0..3).all(|k| c[k] >= 0 && (c[k] as usize) < self.dims[k])
    }

    /// Cell coordinates clamped into the grid.
    #[inline]
    pub fn clamp(&self, c: [i64; 3]) -> [usize; 3] {
        [0, 1, 2].map(|k| c[k].clamp(0, self.dims[k] as i64 - 1) as usize)
    }

    /// Items binned in cell `c`.
    #[inline]
    pub fn cell(&self, c: [usize; 3]) -> &[u32] {
        let l = self.linear(c);
        &self.items[self.start[l] as usize..self.start[l + 1] as usize]
    }

    /// Bins points (item `i` = point `i`); points outside the grid are clamped to its border.
    pub fn bin_points(&mut self, points: &[[f64; 3]]) {
        let n = self.n_cells();
        self.start.clear();
        self.start.resize(n + 1, 0);
        for p in points {
            let l = self.linear(self.clamp(self.coords(*p)));
            self.start[l + 1] += 1;
        }
        self.finish_counts();
        self.items.resize(points.len(), 0);
        for (i, p) in points.iter().enumerate() {
            let l = self.linear(self.clamp(self.coords(*p)));
            self.items[self.fill[l] as usize] = i as u32;
            self.fill[l] += 1;
        }
    }

    /// Bins items into every cell of their clamped cell ranges `ranges[i] = (lo, hi)`.
    pub fn bin_ranges(&mut self, ranges: &[([usize; 3], [usize; 3])]) {
        let n = self.n_cells();
        self.start.clear();
        self.start.resize(n + 1, 0);
        for (lo, hi) in ranges {
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    let row = self.linear([0, y, z]) + 1;
                    for x in lo[0]..=hi[0] {
                        self.start[row + x] += 1;
                    }
                }
            }
        }
        self.finish_counts();
        let total = self.start[n] as usize;
        self.items.resize(total, 0);
        for (i, (lo, hi)) in ranges.iter().enumerate() {
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    let row = self.linear([0, y, z]);
                    for x in lo[0]..=hi[0] {
                        let f = &mut self.fill[row + x];
                        self.items[*f as usize] = i as u32;
                        *f += 1;
                    }
                }
            }
        }
    }

    /// Clamped cell range `[lo, hi]` covered by a box.
    #[inline]
    pub fn cell_range(&self, b: &Aabb) -> ([usize; 3], [usize; 3]) {
        (
            self.clamp(self.coords(b.min)),
            self.clamp(self.coords(b.max)),
        )
    }

    fn finish_counts(&mut self) {
        let n = self.n_cells();
        for l in 0..n {
            self.start[l + 1] += self.start[l];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..n]);
    }
}
