//! Uniform cell grid (broad phase) over the current mesh, rebuilt every step by a counting sort
//! into reused buffers (no allocation after warm-up). Items are node indices (nearest-node
//! search) or triangle indices binned by their bounding boxes (collision guard).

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

    /// Signed cell coordinates of `p` (may lie outside the grid).
    #[inline]
    pub fn coords(&self, p: [f64; 3]) -> [i64; 3] {
        [0, 1, 2].map(|k| ((p[k] - self.origin[k]) * self.inv_h).floor() as i64)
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

    /// Bins boxes (item `i` = box `i`, given by `bbox(i)`) into every cell they overlap.
    pub fn bin_boxes(&mut self, n_items: usize, bbox: impl Fn(usize) -> Aabb) {
        let n = self.n_cells();
        self.start.clear();
        self.start.resize(n + 1, 0);
        for i in 0..n_items {
            let (lo, hi) = self.cell_range(&bbox(i));
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        let l = self.linear([x, y, z]);
                        self.start[l + 1] += 1;
                    }
                }
            }
        }
        self.finish_counts();
        let total = self.start[n] as usize;
        self.items.resize(total, 0);
        for i in 0..n_items {
            let (lo, hi) = self.cell_range(&bbox(i));
            for z in lo[2]..=hi[2] {
                for y in lo[1]..=hi[1] {
                    for x in lo[0]..=hi[0] {
                        let l = self.linear([x, y, z]);
                        self.items[self.fill[l] as usize] = i as u32;
                        self.fill[l] += 1;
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
