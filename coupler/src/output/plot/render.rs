//! Layout and drawing of a [`Plot`]: margins from the text sizes, axes, grid, ticks, series,
//! reference lines, legend.

use super::canvas::{Canvas, Layer, Rect, Rgb, Shape};
use super::ticks::{self, Tick};
use super::{font, Plot, Style, MIN_HEIGHT, MIN_WIDTH};
use std::io;

/// A rendered figure, 8-bit RGB, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    /// The axes' inner rectangle in pixels: [x0, y0, x1, y1), data is clipped to it.
    pub plot_area: [u32; 4],
}

impl Image {
    pub fn pixel(&self, x: u32, y: u32) -> Rgb {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// Distinct colours (the "tab10" palette of matplotlib / Tableau).
const PALETTE: [Rgb; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];
const SHAPES: [Shape; 4] = [
    Shape::Circle,
    Shape::Square,
    Shape::Diamond,
    Shape::Triangle,
];
/// Colour of emphasised series (a Pareto front): stands apart from every palette colour.
pub const EMPHASIS: Rgb = [20, 20, 20];
const WHITE: Rgb = [255, 255, 255];
pub(super) const TEXT: Rgb = [34, 34, 34];
const FRAME: Rgb = [68, 68, 68];
const GRID: Rgb = [225, 225, 225];
const GRID_MINOR: Rgb = [242, 242, 242];
const LEGEND_BORDER: Rgb = [190, 190, 190];

/// One axis: data range in transformed units (log10 for a log axis) and its pixel span.
struct Axis {
    log: bool,
    lo: f64,
    hi: f64,
    p0: f64,
    p1: f64,
}

impl Axis {
    fn transform(&self, v: f64) -> Option<f64> {
        let t = if self.log {
            if v > 0.0 {
                v.log10()
            } else {
                return None;
            }
        } else {
            v
        };
        t.is_finite().then_some(t)
    }
    /// Pixel coordinate of a data value (None if it cannot be shown on this axis).
    fn pixel(&self, v: f64) -> Option<f64> {
        let t = self.transform(v)?;
        let p = self.p0 + (t - self.lo) / (self.hi - self.lo) * (self.p1 - self.p0);
        p.is_finite().then_some(p)
    }
    fn ticks(&self, target: usize) -> Vec<Tick> {
        if self.log {
            ticks::log_ticks(self.lo, self.hi, target)
        } else {
            ticks::linear_ticks(self.lo, self.hi, target)
        }
    }
}

struct LegendEntry {
    label: String,
    color: Rgb,
    line: bool,
    dashed: bool,
    marker: Option<Shape>,
    width: f64,
    radius: f64,
}

/// Render `plot` into an image of `width` × `height` pixels.
pub fn render(plot: &Plot, width: u32, height: u32) -> io::Result<Image> {
    if !(MIN_WIDTH..=16384).contains(&width) || !(MIN_HEIGHT..=16384).contains(&height) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "plot size {width}×{height}: width must be {MIN_WIDTH}…16384 and height \
                 {MIN_HEIGHT}…16384 pixels"
            ),
        ));
    }
    // Text scale: 8-pixel glyphs up to ~1000 px images, doubled for large ones.
    let s = (width / 900).min(height / 600).max(1);
    let sf = f64::from(s);
    let fh = i64::from(font::HEIGHT * s);
    let pad = 12 * i64::from(s);
    let tick_len = 5 * i64::from(s);
    let title_scale = 2 * s;

    let mut x_axis = Axis {
        log: plot.log_x,
        lo: 0.0,
        hi: 1.0,
        p0: 0.0,
        p1: 1.0,
    };
    let mut y_axis = Axis {
        log: plot.log_y,
        ..x_axis
    };
    let (xr, yr) = data_ranges(plot, &x_axis, &y_axis);
    (x_axis.lo, x_axis.hi) = ticks::padded_range(xr.0, xr.1, plot.log_x);
    (y_axis.lo, y_axis.hi) = ticks::padded_range(yr.0, yr.1, plot.log_y);

    // Vertical layout first: it does not depend on the tick labels.
    let top = pad
        + if plot.title.is_empty() {
            0
        } else {
            fh * 2 + 10 * i64::from(s)
        };
    let bottom = tick_len
        + 6 * i64::from(s)
        + fh
        + if plot.x_label.is_empty() {
            0
        } else {
            10 * i64::from(s) + fh
        }
        + pad;
    let plot_y0 = top;
    let plot_y1 = i64::from(height) - bottom;
    y_axis.p0 = plot_y1 as f64;
    y_axis.p1 = plot_y0 as f64;
    let y_ticks = y_axis.ticks(((plot_y1 - plot_y0) / (55 * i64::from(s))).clamp(2, 10) as usize);
    let y_label_w = y_ticks
        .iter()
        .map(|t| i64::from(font::text_width(&t.label, s)))
        .max()
        .unwrap_or(0);
    let left =
        pad + if plot.y_label.is_empty() {
            0
        } else {
            fh + 10 * i64::from(s)
        } + y_label_w
            + 6 * i64::from(s)
            + tick_len;
    let right = pad + 16 * i64::from(s);
    let plot_x0 = left;
    let plot_x1 = (i64::from(width) - right).max(left + 20);
    x_axis.p0 = plot_x0 as f64;
    x_axis.p1 = plot_x1 as f64;
    let x_ticks = x_axis.ticks(((plot_x1 - plot_x0) / (90 * i64::from(s))).clamp(2, 10) as usize);
    let area = Rect {
        x0: plot_x0,
        y0: plot_y0,
        x1: plot_x1,
        y1: plot_y1,
    };

    let mut canvas = Canvas::new(width, height, WHITE);
    // Grid (minor first), then the frame above it.
    for t in x_ticks.iter().filter(|t| !t.major) {
        if let Some(x) = x_axis.pixel(t.value) {
            vline(&mut canvas, x, area, GRID_MINOR);
        }
    }
    for t in y_ticks.iter().filter(|t| !t.major) {
        if let Some(y) = y_axis.pixel(t.value) {
            hline_px(&mut canvas, y, area, GRID_MINOR);
        }
    }
    for t in x_ticks.iter().filter(|t| t.major) {
        if let Some(x) = x_axis.pixel(t.value) {
            vline(&mut canvas, x, area, GRID);
        }
    }
    for t in y_ticks.iter().filter(|t| t.major) {
        if let Some(y) = y_axis.pixel(t.value) {
            hline_px(&mut canvas, y, area, GRID);
        }
    }

    let mut layer = Layer::new(width, height, area);
    let mut legend = Vec::new();
    let mut occupied: Vec<(f64, f64)> = Vec::new();

    // Reference lines below the data.
    let n_series = plot.series.len();
    for (j, h) in plot.hlines.iter().enumerate() {
        let color = PALETTE[(n_series + j) % PALETTE.len()];
        let w = 1.6 * sf;
        if let Some(y) = y_axis.pixel(h.y) {
            layer.clear();
            layer.dashed(
                (area.x0 as f64, y),
                (area.x1 as f64, y),
                w,
                9.0 * sf,
                5.0 * sf,
            );
            canvas.composite(&layer, color);
            let mut x = area.x0 as f64;
            while x < area.x1 as f64 {
                occupied.push((x, y));
                x += 8.0 * sf;
            }
        }
        if !h.label.is_empty() {
            legend.push(LegendEntry {
                label: h.label.clone(),
                color,
                line: true,
                dashed: true,
                marker: None,
                width: w,
                radius: 0.0,
            });
        }
    }

    // Emphasised series first: the thick line (a Pareto front through measured points) lies
    // beneath, and its larger markers ring the data markers drawn on top of it.
    let mut order: Vec<usize> = (0..n_series).collect();
    order.sort_by_key(|&i| !plot.series[i].emphasis);
    let mut legend_series = Vec::new();
    for &i in &order {
        let series = &plot.series[i];
        let color = if series.emphasis {
            EMPHASIS
        } else {
            PALETTE[i % PALETTE.len()]
        };
        let (w, r) = if series.emphasis {
            (3.2 * sf, 6.0 * sf)
        } else {
            (1.8 * sf, 4.0 * sf)
        };
        let shape = SHAPES[i % SHAPES.len()];
        let pts: Vec<Option<(f64, f64)>> = series
            .points
            .iter()
            .map(|&(x, y)| Some((x_axis.pixel(x)?, y_axis.pixel(y)?)))
            .collect();
        layer.clear();
        let lines = series.style != Style::Markers;
        let markers = series.style != Style::Line;
        for (k, p) in pts.iter().enumerate() {
            let Some(p) = *p else { continue };
            occupied.push(p);
            let prev = k.checked_sub(1).and_then(|k| pts[k]);
            let next = pts.get(k + 1).copied().flatten();
            if lines {
                if let Some(q) = prev {
                    layer.segment(q, p, w);
                } else if next.is_none() && !markers {
                    // An isolated point of a line series would be invisible: draw a dot.
                    layer.marker(p, Shape::Circle, w.max(2.0 * sf));
                }
            }
            if markers {
                layer.marker(p, shape, r);
            }
        }
        canvas.composite(&layer, color);
        if !series.label.is_empty() {
            legend_series.push((
                i,
                LegendEntry {
                    label: series.label.clone(),
                    color,
                    line: lines,
                    dashed: false,
                    marker: markers.then_some(shape),
                    width: w,
                    radius: r,
                },
            ));
        }
    }
    // Legend order: the order of the series as given, then the reference lines.
    legend_series.sort_by_key(|(i, _)| *i);
    let mut entries: Vec<LegendEntry> = legend_series.into_iter().map(|(_, e)| e).collect();
    entries.extend(legend);

    // Frame and ticks.
    canvas.stroke_rect(
        Rect {
            x0: area.x0 - 1,
            y0: area.y0 - 1,
            x1: area.x1 + 1,
            y1: area.y1 + 1,
        },
        FRAME,
    );
    let mut last_right = i64::MIN;
    for t in &x_ticks {
        let Some(x) = x_axis.pixel(t.value) else {
            continue;
        };
        let xi = x.round() as i64;
        let len = if t.major { tick_len } else { tick_len / 2 + 1 };
        canvas.fill_rect(
            Rect {
                x0: xi,
                y0: area.y1,
                x1: xi + 1,
                y1: area.y1 + len,
            },
            FRAME,
            1.0,
        );
        if t.major && !t.label.is_empty() {
            let tw = i64::from(font::text_width(&t.label, s));
            let lx = xi - tw / 2;
            if lx > last_right + 4 * i64::from(s) {
                canvas.text(
                    lx,
                    area.y1 + tick_len + 5 * i64::from(s),
                    &t.label,
                    s,
                    TEXT,
                    false,
                );
                last_right = lx + tw;
            }
        }
    }
    let mut last_top = i64::MAX;
    for t in &y_ticks {
        let Some(y) = y_axis.pixel(t.value) else {
            continue;
        };
        let yi = y.round() as i64;
        let len = if t.major { tick_len } else { tick_len / 2 + 1 };
        canvas.fill_rect(
            Rect {
                x0: area.x0 - len - 1,
                y0: yi,
                x1: area.x0 - 1,
                y1: yi + 1,
            },
            FRAME,
            1.0,
        );
        if t.major && !t.label.is_empty() {
            let tw = i64::from(font::text_width(&t.label, s));
            let ty = yi - fh / 2;
            if ty + fh + 2 < last_top {
                canvas.text(
                    area.x0 - tick_len - 6 * i64::from(s) - tw,
                    ty,
                    &t.label,
                    s,
                    TEXT,
                    false,
                );
                last_top = ty;
            }
        }
    }

    // Title, axis labels.
    let mid_x = (area.x0 + area.x1) / 2;
    if !plot.title.is_empty() {
        // A title too long for the double size is drawn at the labels' size.
        let fits =
            |sc: u32| i64::from(font::text_width(&plot.title, sc)) <= i64::from(width) - 2 * pad;
        let sc = if fits(title_scale) { title_scale } else { s };
        let tw = i64::from(font::text_width(&plot.title, sc));
        let tx = (mid_x - tw / 2).clamp(pad, (i64::from(width) - tw - pad).max(pad));
        canvas.text(tx, pad, &plot.title, sc, TEXT, false);
    }
    if !plot.x_label.is_empty() {
        let tw = i64::from(font::text_width(&plot.x_label, s));
        canvas.text(
            mid_x - tw / 2,
            i64::from(height) - pad - fh,
            &plot.x_label,
            s,
            TEXT,
            false,
        );
    }
    if !plot.y_label.is_empty() {
        let tw = i64::from(font::text_width(&plot.y_label, s));
        let mid_y = (area.y0 + area.y1) / 2;
        canvas.text(pad, mid_y + tw / 2, &plot.y_label, s, TEXT, true);
    }

    if !entries.is_empty() {
        draw_legend(&mut canvas, &entries, area, &occupied, s);
    }

    let rgb = canvas.pixels.iter().flatten().copied().collect();
    let plot_area = [area.x0, area.y0, area.x1, area.y1].map(|v| v.max(0) as u32);
    Ok(Image {
        width,
        height,
        rgb,
        plot_area,
    })
}

/// Extent of the drawable data in transformed units: (x range, y range); reference lines
/// count for y only. Empty data gives (∞, −∞), which `padded_range` maps to a unit range.
fn data_ranges(plot: &Plot, x: &Axis, y: &Axis) -> ((f64, f64), (f64, f64)) {
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = xr;
    for s in &plot.series {
        for &(px, py) in &s.points {
            if let (Some(tx), Some(ty)) = (x.transform(px), y.transform(py)) {
                xr = (xr.0.min(tx), xr.1.max(tx));
                yr = (yr.0.min(ty), yr.1.max(ty));
            }
        }
    }
    for h in &plot.hlines {
        if let Some(ty) = y.transform(h.y) {
            yr = (yr.0.min(ty), yr.1.max(ty));
        }
    }
    if xr.0 > xr.1 && yr.0 <= yr.1 {
        xr = (0.0, 1.0);
    }
    (xr, yr)
}

fn vline(canvas: &mut Canvas, x: f64, area: Rect, c: Rgb) {
    let xi = x.round() as i64;
    if xi > area.x0 && xi < area.x1 {
        canvas.fill_rect(
            Rect {
                x0: xi,
                x1: xi + 1,
                ..area
            },
            c,
            1.0,
        );
    }
}

fn hline_px(canvas: &mut Canvas, y: f64, area: Rect, c: Rgb) {
    let yi = y.round() as i64;
    if yi > area.y0 && yi < area.y1 {
        canvas.fill_rect(
            Rect {
                y0: yi,
                y1: yi + 1,
                ..area
            },
            c,
            1.0,
        );
    }
}

/// Legend box in the corner of the axes that covers the fewest drawn points.
fn draw_legend(
    canvas: &mut Canvas,
    entries: &[LegendEntry],
    area: Rect,
    occupied: &[(f64, f64)],
    s: u32,
) {
    let si = i64::from(s);
    let sf = f64::from(s);
    let fh = i64::from(font::HEIGHT * s);
    let row_h = fh + 7 * si;
    let sample_w = 28 * si;
    let label_w = entries
        .iter()
        .map(|e| i64::from(font::text_width(&e.label, s)))
        .max()
        .unwrap_or(0);
    let bw = 8 * si + sample_w + 8 * si + label_w + 10 * si;
    let bh = 6 * si + row_h * entries.len() as i64 + 2 * si;
    let inset = 8 * si;
    let corners = [
        (area.x1 - inset - bw, area.y0 + inset),
        (area.x0 + inset, area.y0 + inset),
        (area.x1 - inset - bw, area.y1 - inset - bh),
        (area.x0 + inset, area.y1 - inset - bh),
    ];
    let rect_at = |(x, y): (i64, i64)| Rect {
        x0: x,
        y0: y,
        x1: x + bw,
        y1: y + bh,
    };
    let best = corners
        .iter()
        .map(|&c| {
            let r = rect_at(c);
            occupied.iter().filter(|p| r.contains(p.0, p.1)).count()
        })
        .enumerate()
        .min_by_key(|&(i, n)| (n, i))
        .map_or(0, |(i, _)| i);
    let r = rect_at(corners[best]);
    canvas.fill_rect(r, WHITE, 0.92);
    canvas.stroke_rect(r, LEGEND_BORDER);
    let mut layer = Layer::new(canvas.width, canvas.height, canvas.bounds());
    for (k, e) in entries.iter().enumerate() {
        let cy = (r.y0 + 6 * si + row_h * k as i64 + row_h / 2) as f64 - 1.0;
        let (xa, xb) = ((r.x0 + 8 * si) as f64, (r.x0 + 8 * si + sample_w) as f64);
        layer.clear();
        if e.line {
            if e.dashed {
                layer.dashed((xa, cy), (xb, cy), e.width, 7.0 * sf, 4.0 * sf);
            } else {
                layer.segment((xa, cy), (xb, cy), e.width);
            }
        }
        if let Some(shape) = e.marker {
            layer.marker(((xa + xb) / 2.0, cy), shape, e.radius);
        }
        canvas.composite(&layer, e.color);
        canvas.text(
            r.x0 + 16 * si + sample_w,
            cy.round() as i64 - fh / 2 + 1,
            &e.label,
            s,
            TEXT,
            false,
        );
    }
}
