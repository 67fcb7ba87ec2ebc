//! A small RGB raster with antialiased drawing.
//!
//! Lines and markers are drawn into a coverage [`Layer`] (coverage = max over shapes, so the
//! joints of a polyline are not blended twice) and then composited once in one colour:
//! `c = c_bg (1 − α) + c_fg α`. Line coverage is the exact box-filter approximation
//! α = clamp(w/2 + ½ − d, 0, 1), d the distance from the pixel centre to the segment.

use super::font;

pub type Rgb = [u8; 3];

/// Integer pixel rectangle [x0, x1) × [y0, y1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x0: i64,
    pub y0: i64,
    pub x1: i64,
    pub y1: i64,
}

impl Rect {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        x >= self.x0 as f64 && x < self.x1 as f64 && y >= self.y0 as f64 && y < self.y1 as f64
    }
}

pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Rgb>,
}

impl Canvas {
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        Self {
            width,
            height,
            pixels: vec![background; width as usize * height as usize],
        }
    }

    pub fn bounds(&self) -> Rect {
        Rect {
            x0: 0,
            y0: 0,
            x1: i64::from(self.width),
            y1: i64::from(self.height),
        }
    }

    fn blend(&mut self, x: i64, y: i64, c: Rgb, a: f32) {
        if x < 0 || y < 0 || x >= i64::from(self.width) || y >= i64::from(self.height) {
            return;
        }
        let p = &mut self.pixels[y as usize * self.width as usize + x as usize];
        for k in 0..3 {
            p[k] = (f32::from(p[k]) * (1.0 - a) + f32::from(c[k]) * a).round() as u8;
        }
    }

    pub fn fill_rect(&mut self, r: Rect, c: Rgb, alpha: f32) {
        for y in r.y0..r.y1 {
            for x in r.x0..r.x1 {
                self.blend(x, y, c, alpha);
            }
        }
    }

    /// One-pixel outline just inside `r`.
    pub fn stroke_rect(&mut self, r: Rect, c: Rgb) {
        self.fill_rect(Rect { y1: r.y0 + 1, ..r }, c, 1.0);
        self.fill_rect(Rect { y0: r.y1 - 1, ..r }, c, 1.0);
        self.fill_rect(Rect { x1: r.x0 + 1, ..r }, c, 1.0);
        self.fill_rect(Rect { x0: r.x1 - 1, ..r }, c, 1.0);
    }

    /// Text with its top-left corner at (x, y), each font pixel a `scale`×`scale` block.
    /// `vertical`: rotated a quarter turn counter-clockwise (reads bottom to top); (x, y) is
    /// then the bottom-left corner of the rotated text.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: u32, c: Rgb, vertical: bool) {
        let s = i64::from(scale);
        let mut dots = Vec::new();
        font::for_each_pixel(text, |dx, dy| dots.push((i64::from(dx), i64::from(dy))));
        for (dx, dy) in dots {
            let (px, py) = if vertical {
                (x + dy * s, y - (dx + 1) * s)
            } else {
                (x + dx * s, y + dy * s)
            };
            for j in 0..s {
                for i in 0..s {
                    self.blend(px + i, py + j, c, 1.0);
                }
            }
        }
    }

    /// Composite a coverage layer in colour `c`.
    pub fn composite(&mut self, layer: &Layer, c: Rgb) {
        let Some(d) = layer.dirty else { return };
        for y in d.y0..d.y1 {
            for x in d.x0..d.x1 {
                let a = layer.alpha[y as usize * layer.width + x as usize];
                if a > 0.0 {
                    self.blend(x, y, c, a.min(1.0));
                }
            }
        }
    }
}

/// Marker shapes, assigned in turn to the series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    Circle,
    Square,
    Diamond,
    Triangle,
}

/// Coverage of antialiased shapes over the canvas, clipped to `clip`.
pub struct Layer {
    width: usize,
    alpha: Vec<f32>,
    clip: Rect,
    dirty: Option<Rect>,
}

impl Layer {
    pub fn new(width: u32, height: u32, clip: Rect) -> Self {
        Self {
            width: width as usize,
            alpha: vec![0.0; width as usize * height as usize],
            clip,
            dirty: None,
        }
    }

    pub fn clear(&mut self) {
        if let Some(d) = self.dirty.take() {
            for y in d.y0..d.y1 {
                let row = y as usize * self.width;
                self.alpha[row + d.x0 as usize..row + d.x1 as usize].fill(0.0);
            }
        }
    }

    fn put(&mut self, x: i64, y: i64, a: f32) {
        if a <= 0.0 || !self.clip.contains(x as f64, y as f64) {
            return;
        }
        let p = &mut self.alpha[y as usize * self.width + x as usize];
        *p = p.max(a);
        let d = self.dirty.get_or_insert(Rect {
            x0: x,
            y0: y,
            x1: x + 1,
            y1: y + 1,
        });
        d.x0 = d.x0.min(x);
        d.y0 = d.y0.min(y);
        d.x1 = d.x1.max(x + 1);
        d.y1 = d.y1.max(y + 1);
    }

    /// Antialiased segment of width `w` with round caps.
    pub fn segment(&mut self, a: (f64, f64), b: (f64, f64), w: f64) {
        let hw = 0.5 * w;
        let m = hw + 2.0;
        let Some((a, b)) = clip_segment(a, b, self.clip, m) else {
            return;
        };
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        let cov = |px: f64, py: f64| -> f32 {
            let t = if len2 > 0.0 {
                (((px - a.0) * dx + (py - a.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (qx, qy) = (a.0 + t * dx - px, a.1 + t * dy - py);
            (hw + 0.5 - (qx * qx + qy * qy).sqrt()).clamp(0.0, 1.0) as f32
        };
        let c = self.clip;
        if dx.abs() >= dy.abs() {
            // March along x; the stroke covers at most hw·len/|dx| ≤ √2·hw rows either side.
            let half = (hw + 1.0) * (len2.sqrt() / dx.abs().max(1e-12)).min(2.0) + 1.0;
            let (xa, xb) = (a.0.min(b.0) - m, a.0.max(b.0) + m);
            for x in (xa.floor() as i64).max(c.x0)..=(xb.ceil() as i64).min(c.x1 - 1) {
                let xc = x as f64 + 0.5;
                let t = if dx != 0.0 {
                    ((xc - a.0) / dx).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let yc = a.1 + t * dy;
                for y in ((yc - half).floor() as i64).max(c.y0)
                    ..=((yc + half).ceil() as i64).min(c.y1 - 1)
                {
                    let v = cov(xc, y as f64 + 0.5);
                    self.put(x, y, v);
                }
            }
        } else {
            let half = (hw + 1.0) * (len2.sqrt() / dy.abs()).min(2.0) + 1.0;
            let (ya, yb) = (a.1.min(b.1) - m, a.1.max(b.1) + m);
            for y in (ya.floor() as i64).max(c.y0)..=(yb.ceil() as i64).min(c.y1 - 1) {
                let yc = y as f64 + 0.5;
                let t = ((yc - a.1) / dy).clamp(0.0, 1.0);
                let xc = a.0 + t * dx;
                for x in ((xc - half).floor() as i64).max(c.x0)
                    ..=((xc + half).ceil() as i64).min(c.x1 - 1)
                {
                    let v = cov(x as f64 + 0.5, yc);
                    self.put(x, y, v);
                }
            }
        }
    }

    /// Dashed segment: dashes of `on` pixels separated by `off` pixels.
    pub fn dashed(&mut self, a: (f64, f64), b: (f64, f64), w: f64, on: f64, off: f64) {
        let Some((a, b)) = clip_segment(a, b, self.clip, w + 2.0) else {
            return;
        };
        let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
        if len == 0.0 {
            return;
        }
        let (ux, uy) = ((b.0 - a.0) / len, (b.1 - a.1) / len);
        let mut s = 0.0;
        while s < len {
            let e = (s + on).min(len);
            self.segment(
                (a.0 + ux * s, a.1 + uy * s),
                (a.0 + ux * e, a.1 + uy * e),
                w,
            );
            s += on + off;
        }
    }

    /// Filled marker of radius `r` centred at `p` (4×4 supersampled coverage).
    pub fn marker(&mut self, p: (f64, f64), shape: Shape, r: f64) {
        if !self.clip.contains(p.0, p.1) {
            return; // markers of points outside the axes are not drawn at all
        }
        let inside = |x: f64, y: f64| -> bool {
            match shape {
                Shape::Circle => x * x + y * y <= r * r,
                Shape::Square => x.abs() <= 0.85 * r && y.abs() <= 0.85 * r,
                Shape::Diamond => x.abs() + y.abs() <= 1.2 * r,
                Shape::Triangle => {
                    // Upward triangle with centroid at the origin, circumradius 1.25 r.
                    let rr = 1.25 * r;
                    y <= 0.5 * rr && (3f64.sqrt() * x.abs() - y) <= rr
                }
            }
        };
        let ext = (1.3 * r).ceil() as i64 + 1;
        let (cx, cy) = (p.0.floor() as i64, p.1.floor() as i64);
        for y in cy - ext..=cy + ext {
            for x in cx - ext..=cx + ext {
                let mut n = 0;
                for j in 0..4 {
                    for i in 0..4 {
                        let sx = x as f64 + (i as f64 + 0.5) / 4.0 - p.0;
                        let sy = y as f64 + (j as f64 + 0.5) / 4.0 - p.1;
                        n += usize::from(inside(sx, sy));
                    }
                }
                self.put(x, y, n as f32 / 16.0);
            }
        }
    }
}

/// Liang–Barsky clip of segment a–b to `r` grown by `margin`; None if it misses entirely.
/// Keeps the rasteriser's loops bounded for points far outside the axes.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    r: Rect,
    margin: f64,
) -> Option<((f64, f64), (f64, f64))> {
    let (xmin, xmax) = (r.x0 as f64 - margin, r.x1 as f64 + margin);
    let (ymin, ymax) = (r.y0 as f64 - margin, r.y1 as f64 + margin);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - xmin),
        (dx, xmax - a.0),
        (-dy, a.1 - ymin),
        (dy, ymax - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 || !t0.is_finite() || !t1.is_finite() {
        return None;
    }
    Some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_keeps_far_segments_bounded_and_inside() {
        let r = Rect {
            x0: 10,
            y0: 10,
            x1: 50,
            y1: 40,
        };
        let (a, b) = clip_segment((-1e6, 20.0), (1e6, 20.0), r, 1.0).unwrap();
        assert!(
            (a.0 - 9.0).abs() < 1e-9 && (b.0 - 51.0).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        assert_eq!((a.1, b.1), (20.0, 20.0));
        assert!(clip_segment((0.0, 0.0), (5.0, 100.0), r, 1.0).is_none());
        let mut layer = Layer::new(60, 50, r);
        layer.segment((-1e300, -1e300), (1e300, 1e300), 2.0);
        layer.segment((0.0, 25.0), (59.0, 25.0), 3.0);
        for y in 0..50 {
            for x in 0..60 {
                if !r.contains(x as f64, y as f64) {
                    assert_eq!(layer.alpha[y * 60 + x], 0.0, "({x},{y}) outside the clip");
                }
            }
        }
        // Width 3 centred on the pixel boundary y = 25: rows 24, 25 fully covered, rows 23
        // and 26 half (their centres are 1.5 from the axis), row 22 not at all.
        assert_eq!(layer.alpha[24 * 60 + 30], 1.0);
        assert_eq!(layer.alpha[25 * 60 + 30], 1.0);
        assert_eq!(layer.alpha[23 * 60 + 30], 0.5);
        assert_eq!(layer.alpha[26 * 60 + 30], 0.5);
        assert_eq!(layer.alpha[22 * 60 + 30], 0.0);
        layer.clear();
        assert!(layer.alpha.iter().all(|&a| a == 0.0));
    }
}
