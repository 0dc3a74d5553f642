//! Figures of result curves (relative permeability, recovery, convergence histories) as SVG
//! and PNG, drawn with `plotters`.
//!
//! Pipelines describe a [`Figure`] (panels of series on linear or log axes, with marks such as
//! a tolerance line or an end point) and this module renders it; the numerics never see a
//! file format. Text uses DejaVu Sans, bundled in the binary (`assets/fonts/`, licence beside
//! it), so PNG output does not depend on the fonts of the machine; the SVG names the generic
//! family `sans-serif`, which every viewer has.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Once;

use ::image::{ImageFormat, RgbImage};
use plotters::coord::combinators::LogCoord;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{write_bytes_atomic, IoError};

/// One curve of a [`Panel`]. Points with a non-finite coordinate, a non-positive one on a log
/// axis, or one outside a fixed axis range are left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text; a series with an empty label is left out of the legend.
    pub label: String,
    /// Data points `(x, y)`, drawn in this order.
    pub points: Vec<(f64, f64)>,
    pub style: Style,
}

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A line through the points.
    Line,
    /// A marker at each point.
    Markers,
    /// A line through the points and a marker at each.
    LineMarkers,
}

/// One axis of a [`Panel`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Axis {
    pub label: String,
    /// `(min, max)`; `None` fits the data (5 % margin; whole decades on a log axis).
    pub range: Option<(f64, f64)>,
    /// Logarithmic (base 10) scale.
    pub log: bool,
}

/// An annotation in data coordinates, drawn dashed in grey with its label.
#[derive(Clone, Debug, PartialEq)]
pub enum Mark {
    /// A vertical line across the panel at `x`.
    Vertical { x: f64, label: String },
    /// A horizontal line across the panel at `y`.
    Horizontal { y: f64, label: String },
    /// A ring around the point `at`.
    Point { at: (f64, f64), label: String },
}

/// One set of axes with its series and marks; the legend goes where it covers the fewest of
/// them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Panel {
    pub x: Axis,
    pub y: Axis,
    /// Coloured in order from a fixed palette.
    pub series: Vec<Series>,
    pub marks: Vec<Mark>,
}

/// A titled figure of panels stacked top to bottom, [`WIDTH`] px wide and
/// [`PANEL_HEIGHT`] px tall per panel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Figure {
    pub title: String,
    pub panels: Vec<Panel>,
}

/// Figure width (px).
pub const WIDTH: u32 = 800;
/// Height of one panel (px); the title shares the first panel's height.
pub const PANEL_HEIGHT: u32 = 560;

impl Figure {
    /// Figure size in pixels `(width, height)`.
    pub fn size(&self) -> (u32, u32) {
        (WIDTH, PANEL_HEIGHT * self.panels.len().max(1) as u32)
    }

    /// The figure as a standalone SVG document.
    pub fn to_svg(&self) -> Result<String, String> {
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, self.size()).into_drawing_area();
            draw(self, &root).map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())?;
        }
        Ok(text)
    }

    /// The figure as an RGB PNG file, with the same layout as [`Figure::to_svg`].
    pub fn to_png_bytes(&self) -> Result<Vec<u8>, String> {
        let (w, h) = self.size();
        let mut pixels = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            draw(self, &root).map_err(|e| e.to_string())?;
            root.present().map_err(|e| e.to_string())?;
        }
        let image = RgbImage::from_raw(w, h, pixels).expect("the buffer is w * h RGB pixels");
        let mut bytes = Vec::new();
        image
            .write_to(&mut std::io::Cursor::new(&mut bytes), ImageFormat::Png)
            .map_err(|e| e.to_string())?;
        Ok(bytes)
    }
}

/// Write `figure` to `<stem>.svg` and `<stem>.png`, each atomically.
pub fn write_figure(figure: &Figure, stem: &Path) -> Result<(), IoError> {
    let svg = with_suffix(stem, ".svg");
    let text = figure.to_svg().map_err(|e| IoError::write(&svg, e))?;
    write_bytes_atomic(&svg, text.as_bytes())?;
    let png = with_suffix(stem, ".png");
    let bytes = figure.to_png_bytes().map_err(|e| IoError::write(&png, e))?;
    write_bytes_atomic(&png, &bytes)
}

/// `stem` with `suffix` appended (not `with_extension`, which would eat a dot in the stem).
fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

// ---------------------------------------------------------------------------------------------
// Rendering

/// The bundled font, registered as plotters' `sans-serif` family.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            panic!("the bundled DejaVu Sans does not parse");
        }
    });
}

/// Series colours (matplotlib's "tab10"), cycled when there are more series.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0xff, 0x7f, 0x0e),
    RGBColor(0x94, 0x67, 0xbd),
    RGBColor(0x8c, 0x56, 0x4b),
    RGBColor(0xe3, 0x77, 0xc2),
    RGBColor(0x17, 0xbe, 0xcf),
];
const MARK: RGBColor = RGBColor(0x55, 0x55, 0x55);
const TITLE_PX: u32 = 24;
const LABEL_PX: u32 = 18;
const TICK_PX: u32 = 14;
const MARK_PX: u32 = 14;
const LINE_W: u32 = 2;
const MARKER_R: i32 = 4;

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(figure: &Figure, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
    register_font();
    root.fill(&WHITE)?;
    let body = root.titled(&figure.title, (FAMILY, TITLE_PX))?;
    let areas = body.split_evenly((figure.panels.len().max(1), 1));
    for (panel, area) in figure.panels.iter().zip(&areas) {
        let x = range(
            &panel.x,
            panel.series.iter().flat_map(|s| &s.points).map(|p| p.0),
        );
        let y = range(
            &panel.y,
            panel.series.iter().flat_map(|s| &s.points).map(|p| p.1),
        );
        match (panel.x.log, panel.y.log) {
            (false, false) => draw_panel(area, panel, x, y)?,
            (false, true) => draw_panel(area, panel, x, log(y))?,
            (true, false) => draw_panel(area, panel, log(x), y)?,
            (true, true) => draw_panel(area, panel, log(x), log(y))?,
        }
    }
    Ok(())
}

/// A log axis over `r`. Its bottom goes a hair lower: plotters finds the first decade tick
/// by rounding up `log10(start)`, which puts a start of exactly `10^k` (as `decades` gives)
/// past its own tick.
fn log(r: Range<f64>) -> LogCoord<f64> {
    (r.start * (1.0 - 1e-9)..r.end).log_scale().into()
}

/// The drawn range of `axis`: its own, or fitted to the usable `values`.
fn range(axis: &Axis, values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = match axis.range {
        Some((lo, hi))
            if lo < hi && lo.is_finite() && hi.is_finite() && (!axis.log || lo > 0.0) =>
        {
            (lo, hi)
        }
        _ if axis.log => decades(values),
        _ => fitted(values),
    };
    lo..hi
}

/// Min and max of the finite values with a 5 % margin; a single value gets ±10 % (±1 at 0).
fn fitted(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        (0.0, 1.0)
    } else if lo == hi {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - d, hi + d)
    } else {
        let m = 0.05 * (hi - lo);
        (lo - m, hi + m)
    }
}

/// The whole decades around the positive finite values; `(1e-3, 1)` when there are none.
fn decades(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return (1e-3, 1.0);
    }
    let (a, mut b) = (lo.log10().floor(), hi.log10().ceil());
    if b <= a {
        b = a + 1.0;
    }
    (10f64.powf(a), 10f64.powf(b))
}

fn draw_panel<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_spec: X,
    y_spec: Y,
) -> DrawResult<DB>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(84)
        .build_cartesian_2d(x_spec, y_spec)?;
    chart
        .configure_mesh()
        .x_desc(panel.x.label.as_str())
        .y_desc(panel.y.label.as_str())
        .axis_desc_style((FAMILY, LABEL_PX))
        .label_style((FAMILY, TICK_PX))
        .max_light_lines(0)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .draw()?;
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let inside = |&(x, y): &(f64, f64)| {
        x.is_finite()
            && y.is_finite()
            && (xr.start..=xr.end).contains(&x)
            && (yr.start..=yr.end).contains(&y)
    };
    for (i, series) in panel.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let points: Vec<(f64, f64)> = series.points.iter().copied().filter(inside).collect();
        let line = matches!(series.style, Style::Line | Style::LineMarkers);
        let markers = matches!(series.style, Style::Markers | Style::LineMarkers);
        let path = LineSeries::new(points.iter().copied(), color.stroke_width(LINE_W));
        // The legend entry belongs to the last element series drawn.
        let drawn = if markers {
            if line {
                chart.draw_series(path)?;
            }
            let dots = points
                .iter()
                .map(|&p| Circle::new(p, MARKER_R, color.filled()));
            chart.draw_series(dots)?
        } else {
            chart.draw_series(path)?
        };
        if !series.label.is_empty() {
            let label = drawn.label(series.label.as_str());
            if line {
                label.legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 24, y)], color.stroke_width(LINE_W))
                });
            } else {
                label.legend(move |(x, y)| Circle::new((x + 12, y), MARKER_R, color.filled()));
            }
        }
    }
    let text = (FAMILY, MARK_PX).into_font().color(&MARK);
    for mark in &panel.marks {
        let (line, anchor, label) = match mark {
            Mark::Vertical { x, label } => {
                (vec![(*x, yr.start), (*x, yr.end)], (*x, yr.end), label)
            }
            Mark::Horizontal { y, label } => {
                (vec![(xr.start, *y), (xr.end, *y)], (xr.start, *y), label)
            }
            Mark::Point { at, label } => (Vec::new(), *at, label),
        };
        if !inside(&anchor) {
            continue;
        }
        if line.is_empty() {
            chart.draw_series(std::iter::once(Circle::new(
                anchor,
                MARKER_R + 4,
                MARK.stroke_width(LINE_W),
            )))?;
        } else {
            chart.draw_series(DashedLineSeries::new(line, 6, 4, MARK.stroke_width(1)))?;
        }
        let (offset, h) = match mark {
            Mark::Vertical { x, .. } if label_left_of(*x, &xr) => ((-4, 4), HPos::Right),
            Mark::Vertical { .. } => ((4, 4), HPos::Left),
            Mark::Horizontal { .. } => ((4, -18), HPos::Left),
            Mark::Point { .. } => ((10, -22), HPos::Left),
        };
        let style = text.clone().pos(Pos::new(h, VPos::Top));
        chart.draw_series(std::iter::once(
            EmptyElement::at(anchor) + Text::new(label.clone(), offset, style),
        ))?;
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        let frac = |v: f64, r: &Range<f64>, log: bool| {
            if log {
                (v / r.start).ln() / (r.end / r.start).ln()
            } else {
                (v - r.start) / (r.end - r.start)
            }
        };
        let at = |(x, y): (f64, f64)| (frac(x, &xr, panel.x.log), frac(y, &yr, panel.y.log));
        chart
            .configure_series_labels()
            .position(legend_position(panel, at))
            .label_font((FAMILY, LABEL_PX))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()?;
    }
    Ok(())
}

/// The legend's place: of the six spots along the top and bottom edges (a third of the width,
/// a quarter of the height each), the one that covers the fewest drawn points, a mark's label
/// counting as many points. `at` maps data to axis fractions (0 to 1 inside the panel).
fn legend_position(panel: &Panel, at: impl Fn((f64, f64)) -> (f64, f64)) -> SeriesLabelPosition {
    const LABEL_WEIGHT: usize = 50;
    let mut covered: Vec<((f64, f64), usize)> = panel
        .series
        .iter()
        .flat_map(|s| &s.points)
        .map(|&p| (at(p), 1))
        .collect();
    for mark in &panel.marks {
        let (x, y) = match mark {
            Mark::Vertical { x, .. } => (at((*x, f64::NAN)).0, 1.0),
            Mark::Horizontal { y, .. } => (0.0, at((f64::NAN, *y)).1),
            Mark::Point { at: p, .. } => at(*p),
        };
        // The label runs about a quarter of the width from its anchor, to either side.
        for dx in [-0.25, 0.0, 0.25] {
            covered.push(((x + dx, y), LABEL_WEIGHT));
        }
    }
    use SeriesLabelPosition::*;
    let spots = [
        (UpperRight, 2, true),
        (UpperLeft, 0, true),
        (UpperMiddle, 1, true),
        (LowerRight, 2, false),
        (LowerLeft, 0, false),
        (LowerMiddle, 1, false),
    ];
    let cost = |&(_, column, upper): &(SeriesLabelPosition, i32, bool)| -> usize {
        let x0 = f64::from(column) / 3.0;
        covered
            .iter()
            .filter(|((x, y), _)| {
                (x0..=x0 + 1.0 / 3.0).contains(x) && if upper { *y >= 0.75 } else { *y <= 0.25 }
            })
            .map(|(_, w)| w)
            .sum()
    };
    // The first spot of least cost (`min_by_key` would keep the last).
    let best =
        spots.iter().map(cost).enumerate().fold(
            (0, usize::MAX),
            |b, (i, c)| {
                if c < b.1 {
                    (i, c)
                } else {
                    b
                }
            },
        );
    spots.into_iter().nth(best.0).expect("six spots").0
}

/// Whether a vertical mark at `x` is labelled on its left: on the side towards the nearer
/// edge of the panel (a residual saturation's line has the measurements on its inner side),
/// unless that leaves less than a quarter of the width for the text.
fn label_left_of(x: f64, range: &Range<f64>) -> bool {
    let f = (x - range.start) / (range.end - range.start);
    if f < 0.5 {
        f >= 0.25
    } else {
        f > 0.75
    }
}

/// A tick label: plain decimals for 1e-3 <= |v| < 1e5, else `1e-4` / `2.5e6`.
fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e5).contains(&a) {
        let text = format!("{v:.6}");
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        let text = format!("{v:.2e}");
        let (m, e) = text.split_once('e').expect("{:e} has an exponent");
        format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
    }
}

/// The contents of an SVG's `<text>` elements, as written (XML-escaped), in order.
#[cfg(test)]
pub(crate) fn svg_texts(svg: &str) -> Vec<&str> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let (_, rest) = t.split_once('>')?;
            Some(rest.split_once("</text>")?.0.trim())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::image::Rgb;

    fn series(label: &str, points: Vec<(f64, f64)>, style: Style) -> Series {
        Series {
            label: label.into(),
            points,
            style,
        }
    }

    fn axis(label: &str, range: Option<(f64, f64)>, log: bool) -> Axis {
        Axis {
            label: label.into(),
            range,
            log,
        }
    }

    fn two_curves() -> Figure {
        Figure {
            title: "relative permeability <drainage> & \"more\"".into(),
            panels: vec![Panel {
                x: axis("S_w", Some((0.0, 1.0)), false),
                y: axis("kr", Some((0.0, 1.0)), false),
                series: vec![
                    series(
                        "kr_w",
                        vec![(0.2, 0.0), (0.5, 0.2), (0.9, 0.8)],
                        Style::LineMarkers,
                    ),
                    series(
                        "kr_nw",
                        vec![(0.2, 0.9), (0.5, 0.3), (0.9, 0.05)],
                        Style::Line,
                    ),
                ],
                marks: vec![Mark::Vertical {
                    x: 0.2,
                    label: "S_wr".into(),
                }],
            }],
        }
    }

    #[test]
    fn svg_has_a_path_per_line_a_circle_per_marker_and_escaped_text() {
        let svg = two_curves().to_svg().unwrap();
        assert!(svg.contains("width=\"800\" height=\"560\""), "{svg}");
        // Per series colour: its data line and its legend sample; markers only for kr_w.
        let stroked = |c: RGBColor| format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
        let lines = |c| {
            svg.matches(&format!(
                "<polyline fill=\"none\" opacity=\"1\" {}",
                stroked(c)
            ))
            .count()
        };
        assert_eq!((lines(PALETTE[0]), lines(PALETTE[1])), (2, 2), "{svg}");
        assert_eq!(svg.matches("<circle").count(), 3);
        // The vertical mark's dashes.
        assert!(lines(MARK) > 10);
        let texts = svg_texts(&svg);
        for text in [
            "relative permeability &lt;drainage&gt; &amp; &quot;more&quot;",
            "S_w",
            "kr",
            "kr_w",
            "kr_nw",
            "S_wr",
            "0",
            "1",
        ] {
            assert!(texts.contains(&text), "no {text} in {texts:?}");
        }
        assert!(svg.contains("font-family=\"sans-serif\""));
    }

    #[test]
    fn points_off_a_log_axis_or_outside_a_fixed_range_are_left_out() {
        let figure = Figure {
            title: "t".into(),
            panels: vec![Panel {
                x: axis("x", Some((0.0, 1.0)), false),
                y: axis("y", None, true),
                series: vec![series(
                    "",
                    vec![
                        (0.1, 1e-3),
                        (0.2, 0.0),
                        (0.3, -1.0),
                        (1.5, 0.1),
                        (0.4, f64::NAN),
                        (0.5, 0.5),
                    ],
                    Style::Markers,
                )],
                ..Panel::default()
            }],
        };
        let svg = figure.to_svg().unwrap();
        assert_eq!(svg.matches("<circle").count(), 2, "{svg}");
        // The fitted log range is whole decades, 1e-3 to 1.
        let texts = svg_texts(&svg);
        for tick in ["0.001", "0.01", "0.1", "1"] {
            assert!(texts.contains(&tick), "{texts:?}");
        }
    }

    #[test]
    fn marks_are_dashed_lines_and_rings_with_labels() {
        let figure = Figure {
            title: "t".into(),
            panels: vec![Panel {
                x: axis("iteration", None, false),
                y: axis("residual", None, true),
                series: vec![series("", vec![(0.0, 1.0), (10.0, 1e-5)], Style::Line)],
                marks: vec![
                    Mark::Horizontal {
                        y: 1e-4,
                        label: "tolerance 1e-4".into(),
                    },
                    Mark::Point {
                        at: (5.0, 1e-2),
                        label: "here".into(),
                    },
                    // Outside the panel: not drawn.
                    Mark::Vertical {
                        x: 100.0,
                        label: "far".into(),
                    },
                ],
            }],
        };
        let svg = figure.to_svg().unwrap();
        let texts = svg_texts(&svg);
        assert!(texts.contains(&"tolerance 1e-4") && texts.contains(&"here"));
        assert!(!texts.contains(&"far"));
        assert_eq!(svg.matches("<circle").count(), 1);
        // The data line and the dashes of the tolerance line.
        assert!(svg.matches("<polyline").count() > 2, "{svg}");
    }

    #[test]
    fn png_decodes_at_the_figure_size_with_the_series_colours_in_the_plot_area() {
        let mut figure = two_curves();
        figure.panels.push(figure.panels[0].clone());
        let bytes = figure.to_png_bytes().unwrap();
        let image = ::image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (WIDTH, 2 * PANEL_HEIGHT));
        let [r, g, b] = [PALETTE[0].0, PALETTE[0].1, PALETTE[0].2];
        for half in 0..2 {
            let coloured = (100..WIDTH - 20)
                .flat_map(|x| {
                    (half * PANEL_HEIGHT + 60..(half + 1) * PANEL_HEIGHT - 60).map(move |y| (x, y))
                })
                .filter(|&(x, y)| *image.get_pixel(x, y) == Rgb([r, g, b]))
                .count();
            assert!(
                coloured > 100,
                "panel {half}: {coloured} pixels of kr_w's colour"
            );
        }
        // Text rendered with the bundled font: dark pixels in the title band.
        let dark = (0..WIDTH)
            .flat_map(|x| (0..30).map(move |y| (x, y)))
            .filter(|&(x, y)| image.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(dark > 50, "{dark} dark pixels in the title");
    }

    #[test]
    fn empty_and_degenerate_figures_render() {
        let empty = Figure::default();
        assert!(empty.to_svg().unwrap().contains("</svg>"));
        let flat = Figure {
            title: String::new(),
            panels: vec![Panel {
                series: vec![series("a", vec![(1.0, 2.0)], Style::LineMarkers)],
                ..Panel::default()
            }],
        };
        assert!(flat.to_svg().unwrap().contains("<circle"));
        assert!(flat.to_png_bytes().is_ok());
    }

    #[test]
    fn fitted_and_log_ranges() {
        assert_eq!(fitted([0.0, 10.0].into_iter()), (-0.5, 10.5));
        assert_eq!(fitted([0.0].into_iter()), (-1.0, 1.0));
        assert_eq!(fitted(std::iter::empty()), (0.0, 1.0));
        assert_eq!(decades([3e-5, 0.2, -1.0].into_iter()), (1e-5, 1.0));
        assert_eq!(decades([1.0].into_iter()), (1.0, 10.0));
        let log = axis("", Some((0.0, 1.0)), true);
        assert_eq!(range(&log, [0.05, 0.5].into_iter()), 1e-2..1.0);
    }

    #[test]
    fn legend_goes_where_it_covers_the_fewest_points_and_labels() {
        let unit = |p: (f64, f64)| p;
        let rising = Panel {
            series: vec![series(
                "a",
                (0..=10)
                    .map(|i| (i as f64 / 10.0, i as f64 / 10.0))
                    .collect(),
                Style::Line,
            )],
            ..Panel::default()
        };
        // A rising line fills the upper right and lower left: the upper left is free.
        assert!(matches!(
            legend_position(&rising, unit),
            SeriesLabelPosition::UpperLeft
        ));
        let mut labelled = rising.clone();
        labelled.marks.push(Mark::Vertical {
            x: 0.1,
            label: "S_wr".into(),
        });
        labelled.series[0].points.retain(|p| p.0 < 0.6);
        // The upper left now holds a label; the upper right is empty.
        assert!(matches!(
            legend_position(&labelled, unit),
            SeriesLabelPosition::UpperRight
        ));
    }

    #[test]
    fn vertical_marks_are_labelled_towards_the_nearer_edge_with_room() {
        let r = 0.0..1.0;
        assert!(label_left_of(0.35, &r) && !label_left_of(0.1, &r));
        assert!(!label_left_of(0.7, &r) && label_left_of(0.9, &r));
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(0.0), "0");
        assert_eq!(tick_label(0.2), "0.2");
        assert_eq!(tick_label(1500.0), "1500");
        assert_eq!(tick_label(1e-4), "1e-4");
        assert_eq!(tick_label(2.5e-12), "2.5e-12");
    }

    #[test]
    fn write_figure_writes_both_files() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("kr.v2");
        let figure = two_curves();
        write_figure(&figure, &stem).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("kr.v2.svg")).unwrap();
        assert_eq!(svg, figure.to_svg().unwrap());
        let png = std::fs::read(dir.path().join("kr.v2.png")).unwrap();
        assert_eq!(png, figure.to_png_bytes().unwrap());
    }
}
