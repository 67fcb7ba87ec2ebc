//! PNG line plots drawn by an own rasteriser (antialiased lines and markers) with an embedded
//! bitmap font, so that a clean machine without fontconfig or system fonts renders them.
//!
//! A [`Plot`] has series (lines, markers or both; an `emphasis` series such as a Pareto front
//! is drawn thicker, beneath the others so that its larger markers ring their points), dashed horizontal reference lines ([`HLine`], e.g. the
//! adiabatic and isothermal pressure estimates), linear or logarithmic axes with numeric tick
//! labels, a title, axis labels and a legend placed in the corner that hides the fewest points.
//! Non-finite points (and non-positive ones on a log axis) are skipped and break the line.

mod canvas;
mod font;
mod pareto;
mod render;
mod ticks;

pub use canvas::Rgb;
pub use pareto::pareto_front;
pub use render::{render, Image};

use std::io;
use std::path::Path;

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Style {
    #[default]
    Line,
    Markers,
    LineMarkers,
}

/// One data series, drawn in order (emphasised series first, beneath the others).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    /// Drawn thicker, in near-black, with larger markers, beneath the other series.
    pub emphasis: bool,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Self {
        Self {
            label: label.into(),
            points,
            style,
            emphasis: false,
        }
    }
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, points, Style::Line)
    }
    pub fn markers(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, points, Style::Markers)
    }
    pub fn line_markers(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self::new(label, points, Style::LineMarkers)
    }
    pub fn emphasized(mut self) -> Self {
        self.emphasis = true;
        self
    }
}

/// A dashed horizontal reference line across the axes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HLine {
    pub label: String,
    pub y: f64,
}

impl HLine {
    pub fn new(label: impl Into<String>, y: f64) -> Self {
        Self {
            label: label.into(),
            y,
        }
    }
}

/// A complete figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub log_y: bool,
    pub series: Vec<Series>,
    pub hlines: Vec<HLine>,
}

/// Smallest image the layout fits in.
pub const MIN_WIDTH: u32 = 200;
pub const MIN_HEIGHT: u32 = 150;

/// Render `plot` and write it as an 8-bit RGB PNG (atomically).
///
/// `width` × `height` must be at least [`MIN_WIDTH`] × [`MIN_HEIGHT`] and at most 16384 each;
/// otherwise an `InvalidInput` error. 1000 × 650 suits a report page.
pub fn write_png(plot: &Plot, path: &Path, width: u32, height: u32) -> io::Result<()> {
    write_image(&render(plot, width, height)?, path)
}

/// Render `plots` as panels of `width` × `height` each, `columns` to a row (left to right, then
/// top to bottom; an incomplete last row is left white), into one PNG.
pub fn write_png_grid(
    plots: &[Plot],
    columns: usize,
    path: &Path,
    width: u32,
    height: u32,
) -> io::Result<()> {
    if plots.is_empty() || columns == 0 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "a grid of plots needs at least one plot and one column",
        ));
    }
    let cols = columns.min(plots.len());
    let rows = plots.len().div_ceil(cols);
    let (w, h) = (width as usize, height as usize);
    let full_w = cols * w;
    let mut rgb = vec![255u8; 3 * full_w * rows * h];
    for (k, plot) in plots.iter().enumerate() {
        let panel = render(plot, width, height)?;
        let (x0, y0) = ((k % cols) * w, (k / cols) * h);
        for y in 0..h {
            let src = &panel.rgb[3 * y * w..3 * (y + 1) * w];
            let at = 3 * ((y0 + y) * full_w + x0);
            rgb[at..at + 3 * w].copy_from_slice(src);
        }
    }
    write_image(
        &Image {
            width: full_w as u32,
            height: (rows * h) as u32,
            rgb,
            plot_area: [0, 0, full_w as u32, (rows * h) as u32],
        },
        path,
    )
}

fn write_image(image: &Image, path: &Path) -> io::Result<()> {
    crate::output::write_atomic(path, |w| {
        let mut enc = png::Encoder::new(w, image.width, image.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(io::Error::other)?;
        writer
            .write_image_data(&image.rgb)
            .map_err(io::Error::other)?;
        writer.finish().map_err(io::Error::other)
    })
}

#[cfg(test)]
mod tests;
