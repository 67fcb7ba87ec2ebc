//! Rendering tests: clipping, degenerate data, PNG round trip.

use super::*;

/// First palette colour, taken by series 0.
const BLUE: Rgb = [31, 119, 180];

fn count_color(img: &Image, c: Rgb, inside: bool) -> usize {
    let [x0, y0, x1, y1] = img.plot_area;
    let mut n = 0;
    for y in 0..img.height {
        for x in 0..img.width {
            let in_area = x >= x0 && x < x1 && y >= y0 && y < y1;
            if in_area == inside && img.pixel(x, y) == c {
                n += 1;
            }
        }
    }
    n
}

fn base() -> Plot {
    Plot {
        title: "Mean pressure".into(),
        x_label: "time [s]".into(),
        y_label: "p [Pa]".into(),
        ..Default::default()
    }
}

#[test]
fn series_are_drawn_inside_the_axes_only() {
    let mut plot = base();
    // A thick line from corner to corner and beyond-range markers at the data extremes: the
    // stroke and markers at the edge must be clipped to the axes.
    plot.series.push(
        Series::line_markers("diag", vec![(0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0)])
            .emphasized(),
    );
    let img = render(&plot, 400, 300).unwrap();
    let dark = render::EMPHASIS;
    assert!(count_color(&img, dark, true) > 200);
    // Only the legend sample (inside the axes) carries the colour: nothing outside.
    assert_eq!(count_color(&img, dark, false), 0);
    let [x0, y0, x1, y1] = img.plot_area;
    assert!(x0 > 20 && y0 > 20 && x1 < 400 && y1 < 280 && x1 > x0 + 100 && y1 > y0 + 100);
}

#[test]
fn degenerate_data_renders_without_panic() {
    let cases: Vec<Vec<(f64, f64)>> = vec![
        vec![],
        vec![(1.0, 2.0)],
        vec![(1.0, 5.0), (2.0, 5.0), (3.0, 5.0)],
        vec![(f64::NAN, 1.0), (f64::INFINITY, f64::NEG_INFINITY)],
        vec![(-1.0, -1.0), (0.0, 0.0), (1e-300, 1e300)],
        vec![(-f64::MAX, f64::MAX), (f64::MAX, -f64::MAX)],
        vec![(0.0, 0.0), (0.0, 0.0)],
    ];
    for (k, pts) in cases.into_iter().enumerate() {
        for (log_x, log_y) in [(false, false), (true, true), (false, true)] {
            for style in [Style::Line, Style::Markers, Style::LineMarkers] {
                let mut plot = base();
                plot.log_x = log_x;
                plot.log_y = log_y;
                plot.series.push(Series::new("s", pts.clone(), style));
                plot.series.push(Series::line("", vec![]));
                plot.hlines.push(HLine::new("ref", 3.0));
                plot.hlines.push(HLine::new("bad", f64::NAN));
                let img = render(&plot, 300, 200)
                    .unwrap_or_else(|e| panic!("case {k} log {log_x}/{log_y}: {e}"));
                assert_eq!(img.rgb.len(), 300 * 200 * 3);
            }
        }
    }
}

#[test]
fn single_point_and_nan_gaps_are_visible() {
    let mut plot = base();
    plot.series.push(Series::line("one", vec![(2.0, 3.0)]));
    let img = render(&plot, 300, 200).unwrap();
    assert!(
        count_color(&img, BLUE, true) > 3,
        "an isolated point is drawn as a dot"
    );

    // A NaN breaks the line: the gap between x = 1 and x = 3 stays empty at mid-height.
    let mut plot = base();
    plot.series.push(Series::line(
        "gap",
        vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (2.0, f64::NAN),
            (3.0, 0.0),
            (4.0, 0.0),
        ],
    ));
    let img = render(&plot, 400, 300).unwrap();
    let [x0, y0, x1, y1] = img.plot_area;
    let row = (y0 + y1) / 2;
    let px = |xv: f64| {
        let (lo, hi) = (-0.16, 4.16); // 4 % padding of [0, 4]
        (x0 as f64 + (xv - lo) / (hi - lo) * (x1 - x0) as f64) as u32
    };
    let hits = |a: f64, b: f64| {
        (px(a)..px(b))
            .filter(|&x| (row - 2..=row + 2).any(|y| img.pixel(x, y) == BLUE))
            .count()
    };
    assert!(hits(0.2, 0.8) > 10);
    assert_eq!(hits(1.3, 2.7), 0);
    assert!(hits(3.2, 3.8) > 10);
}

#[test]
fn png_file_decodes_to_the_rendered_image() {
    let dir = std::env::temp_dir().join(format!("output-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut plot = base();
    plot.log_x = true;
    plot.log_y = true;
    plot.series
        .push(Series::markers("a", vec![(1e-3, 1e-1), (1e-1, 1e-3)]));
    plot.hlines.push(HLine::new("ref", 1e-2));
    let path = dir.join("p.png");
    write_png(&plot, &path, 320, 240).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (320, 240));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(
        &buf[..info.buffer_size()],
        &render(&plot, 320, 240).unwrap().rgb[..]
    );
    let e = write_png(&plot, &dir.join("tiny.png"), 10, 10).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
    assert!(!dir.join("tiny.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_title_too_long_for_the_double_size_stays_inside_the_image() {
    let mut plot = base();
    plot.series
        .push(Series::line("a", vec![(0.0, 0.0), (1.0, 1.0)]));
    // 100 characters: 1600 px at the title's double size, 800 px at the labels' size.
    plot.title = "t".repeat(50) + &"w".repeat(50);
    let img = render(&plot, 1000, 650).unwrap();
    let [_, y0, _, _] = img.plot_area;
    // The title's band (above the axes): its rightmost text pixel leaves the right margin.
    let right = (0..y0)
        .flat_map(|y| (0..img.width).map(move |x| (x, y)))
        .filter(|&(x, y)| img.pixel(x, y) == render::TEXT)
        .map(|(x, _)| x)
        .max()
        .expect("the title is drawn");
    assert!(right < 1000 - 12, "title reaches x = {right}");
}
