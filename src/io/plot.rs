//! Line plots of result curves (relative permeability against saturation, recovery against
//! time) as SVG and PNG, without a plotting dependency.
//!
//! A [`Plot`] is laid out once into shapes in pixel coordinates (a `Scene`); the SVG writer
//! prints those shapes and the PNG writer rasterises them, so both files show the same
//! layout. PNG text uses a built-in 5×7 bitmap font; the SVG uses a monospace font of the same
//! advance (12 px) and cap height (about 14 px), so text measurements hold for both.

use std::path::{Path, PathBuf};

use ::image::{ImageFormat, Rgb, RgbImage};

use super::{write_bytes_atomic, xml_escape, IoError};

/// One curve of a [`Plot`]. Points with a non-finite coordinate are skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text; a series with an empty label is left out of the legend.
    pub label: String,
    /// Data points `(x, y)`, drawn in this order.
    pub points: Vec<(f64, f64)>,
    /// How the points are drawn.
    pub style: Style,
}

/// How a [`Series`] is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A line through the points.
    Line,
    /// A dot at each point.
    Markers,
    /// A line through the points and a dot at each.
    LineMarkers,
}

impl Style {
    fn has_line(self) -> bool {
        matches!(self, Style::Line | Style::LineMarkers)
    }

    fn has_markers(self) -> bool {
        matches!(self, Style::Markers | Style::LineMarkers)
    }
}

/// A 640×480 line plot: axes with ticks, labels, a title and a legend.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Axis range `(min, max)`; `None` fits the data with a 5 % margin.
    pub x_range: Option<(f64, f64)>,
    /// Axis range `(min, max)`; `None` fits the data with a 5 % margin.
    pub y_range: Option<(f64, f64)>,
    /// Curves, coloured in order from a fixed palette.
    pub series: Vec<Series>,
}

impl Plot {
    /// The plot as a standalone SVG 1.1 document, 640×480.
    pub fn to_svg(&self) -> String {
        svg(&layout(self))
    }

    /// The plot as a 640×480 RGB PNG file, with the same layout as [`Plot::to_svg`].
    pub fn to_png_bytes(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        raster(&layout(self))
            .write_to(&mut std::io::Cursor::new(&mut bytes), ImageFormat::Png)
            .expect("PNG encoding into memory cannot fail");
        bytes
    }
}

/// Write `plot` to `<stem>.svg` and `<stem>.png`, each atomically.
pub fn write_plot(plot: &Plot, stem: &Path) -> Result<(), IoError> {
    write_bytes_atomic(&with_suffix(stem, ".svg"), plot.to_svg().as_bytes())?;
    write_bytes_atomic(&with_suffix(stem, ".png"), &plot.to_png_bytes())
}

/// `stem` with `suffix` appended (not `with_extension`, which would eat a dot in the stem).
fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut name = stem.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

// ---------------------------------------------------------------------------------------------
// Layout

type Pt = (f64, f64);
type Color = [u8; 3];

const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;
/// Series colours (matplotlib's "tab10"), cycled when there are more series.
const PALETTE: [Color; 8] = [
    [0x1f, 0x77, 0xb4],
    [0xd6, 0x27, 0x28],
    [0x2c, 0xa0, 0x2c],
    [0xff, 0x7f, 0x0e],
    [0x94, 0x67, 0xbd],
    [0x8c, 0x56, 0x4b],
    [0xe3, 0x77, 0xc2],
    [0x17, 0xbe, 0xcf],
];
const BLACK: Color = [0, 0, 0];
const WHITE: Color = [255, 255, 255];
const GRID: Color = [225, 225, 225];
const LEGEND_EDGE: Color = [160, 160, 160];

/// Bitmap font scale: each font pixel is a 2×2 block.
const FONT_SCALE: i64 = 2;
/// Advance of one character, in pixels (5 font pixels and a 1 pixel gap, scaled).
const CHAR_W: f64 = 12.0;
/// Height of capitals and digits, in pixels.
const TEXT_H: f64 = 14.0;
/// A monospace font at 20 px advances 0.6 em = CHAR_W and has caps of about TEXT_H.
const SVG_FONT_SIZE: u32 = 20;

/// Centre of the (vertical) y-axis label.
const Y_LABEL_X: f64 = 16.0;
const TICK_LEN: f64 = 5.0;
const GAP: f64 = 4.0;
const LINE_W: f64 = 2.0;
const MARKER_R: f64 = 3.5;
const LEGEND_ROW: f64 = 20.0;
const LEGEND_SAMPLE: f64 = 30.0;
const LEGEND_PAD: f64 = 8.0;
/// Points are mapped no further than this many pixels off the image, so that far outliers
/// under a fixed range cannot blow up SVG numbers.
const FAR: f64 = 1e6;

/// An axis tick: its data value and its label.
#[derive(Clone, Debug, PartialEq)]
struct Tick {
    value: f64,
    label: String,
}

/// Ticks at the multiples of a "nice" step (1, 2 or 5 × 10^k) inside `lo..=hi`, the step
/// chosen so that the count is closest to 5 or 6 (the finer step on a tie).
fn nice_ticks(lo: f64, hi: f64) -> Vec<Tick> {
    let k0 = (hi - lo).log10().floor() as i32;
    // Best so far: (distance of the count from 5.5, first multiple, count, mantissa, exponent).
    let mut best: Option<(f64, i64, i64, i64, i32)> = None;
    for exp in k0 - 1..=k0 {
        for mantissa in [1, 2, 5] {
            let step = mantissa as f64 * 10f64.powi(exp);
            // The tolerance keeps a range end that is a multiple of the step despite rounding.
            let first = (lo / step - 1e-9).ceil();
            let count = (hi / step + 1e-9).floor() - first + 1.0;
            // A guard against ranges too narrow or too wide for f64 steps.
            if !(1.0..=1000.0).contains(&count) {
                continue;
            }
            let score = (count - 5.5).abs();
            if best.is_none_or(|b| score < b.0) {
                best = Some((score, first as i64, count as i64, mantissa, exp));
            }
        }
    }
    let Some((_, first, count, mantissa, exp)) = best else {
        return Vec::new();
    };
    (first..first + count)
        .map(|n| Tick {
            value: decimal(n * mantissa, exp),
            label: tick_label(n * mantissa, exp),
        })
        .collect()
}

/// `int × 10^exp` as the nearest f64 (dividing by an exact power of ten rounds once).
fn decimal(int: i64, exp: i32) -> f64 {
    if exp >= 0 {
        int as f64 * 10f64.powi(exp)
    } else {
        int as f64 / 10f64.powi(-exp)
    }
}

/// The label of tick `int × 10^exp`: fixed-point with as many decimals as the step needs, or
/// scientific (`2.5e-6`) for very small or large steps, built from the integer so it is exact.
fn tick_label(int: i64, exp: i32) -> String {
    if (-4..=4).contains(&exp) {
        let decimals = (-exp).max(0) as usize;
        // Adding 0.0 turns -0.0 into 0.0.
        return format!("{:.*}", decimals, decimal(int, exp) + 0.0);
    }
    if int == 0 {
        return "0".to_string();
    }
    let digits = int.unsigned_abs().to_string();
    let power = exp + digits.len() as i32 - 1;
    let (lead, rest) = digits.trim_end_matches('0').split_at(1);
    let sign = if int < 0 { "-" } else { "" };
    let dot = if rest.is_empty() { "" } else { "." };
    format!("{sign}{lead}{dot}{rest}e{power}")
}

/// An axis range that can be drawn: finite, ordered and of non-zero width. A single value (one
/// point, a constant series) gets a range around it; anything non-finite gets 0..1.
fn usable_range(a: f64, b: f64) -> (f64, f64) {
    let (lo, hi) = (a.min(b), a.max(b));
    if !(a.is_finite() && b.is_finite() && (hi - lo).is_finite()) {
        return (0.0, 1.0);
    }
    // Narrower than this, tick values could not be told apart in f64.
    if hi - lo > 1e-9 * lo.abs().max(hi.abs()) {
        return (lo, hi);
    }
    let mid = 0.5 * (lo + hi);
    let half = if mid == 0.0 { 1.0 } else { 0.1 * mid.abs() };
    (mid - half, mid + half)
}

/// The range of `values` widened by 5 % on each side, so that no point sits on the frame.
fn fitted_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (lo, hi) = usable_range(lo, hi);
    let margin = 0.05 * (hi - lo);
    (lo - margin, hi + margin)
}

/// One axis: its data range and ticks.
struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<Tick>,
}

impl Axis {
    fn new(range: Option<(f64, f64)>, values: impl Iterator<Item = f64>) -> Axis {
        let (lo, hi) = match range {
            Some((a, b)) => usable_range(a, b),
            None => fitted_range(values),
        };
        Axis {
            lo,
            hi,
            ticks: nice_ticks(lo, hi),
        }
    }

    /// Position of `v` along the axis, 0 at `lo` and 1 at `hi`.
    fn frac(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }
}

/// The points of a series with both coordinates finite.
fn finite(points: &[Pt]) -> impl Iterator<Item = Pt> + '_ {
    points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

/// A rectangle in pixel coordinates (y down).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Area {
    left: f64,
    top: f64,
    right: f64,
    bottom: f64,
}

impl Area {
    const IMAGE: Area = Area {
        left: 0.0,
        top: 0.0,
        right: WIDTH as f64,
        bottom: HEIGHT as f64,
    };

    fn grow(self, d: f64) -> Area {
        Area {
            left: self.left - d,
            top: self.top - d,
            right: self.right + d,
            bottom: self.bottom + d,
        }
    }

    fn contains(self, (x, y): Pt) -> bool {
        (self.left..=self.right).contains(&x) && (self.top..=self.bottom).contains(&y)
    }

    /// Pixel position of data point `p` in this plot area.
    fn to_px(self, p: Pt, x: &Axis, y: &Axis) -> Pt {
        let px = self.left + x.frac(p.0) * (self.right - self.left);
        let py = self.bottom - y.frac(p.1) * (self.bottom - self.top);
        (px.clamp(-FAR, FAR), py.clamp(-FAR, FAR))
    }
}

/// The pixel centre nearest to `v`, where a 1 px line is sharp.
fn snap(v: f64) -> f64 {
    (v - 0.5).round() + 0.5
}

fn text_width(text: &str) -> f64 {
    text.chars().count() as f64 * CHAR_W
}

/// Where a text's anchor point lies along it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Anchor {
    Start,
    Middle,
    End,
}

/// A drawing primitive in pixel coordinates.
#[derive(Clone, Debug, PartialEq)]
enum Shape {
    Line {
        a: Pt,
        b: Pt,
        width: f64,
        color: Color,
    },
    Polyline {
        points: Vec<Pt>,
        width: f64,
        color: Color,
    },
    Dot {
        centre: Pt,
        radius: f64,
        color: Color,
    },
    Rect {
        area: Area,
        fill: Option<Color>,
        stroke: Color,
    },
    /// Black text; `at` is the anchor along the text and the middle of its cap height across
    /// it. Vertical text reads upwards.
    Text {
        at: Pt,
        text: String,
        anchor: Anchor,
        vertical: bool,
    },
}

fn line(a: Pt, b: Pt, color: Color) -> Shape {
    Shape::Line {
        a,
        b,
        width: 1.0,
        color,
    }
}

fn text(at: Pt, text: &str, anchor: Anchor) -> Shape {
    Shape::Text {
        at,
        text: text.to_string(),
        anchor,
        vertical: false,
    }
}

/// A laid-out plot: shapes drawn in order `below` (grid), `data` (clipped to `area`), `above`
/// (frame, ticks, text, legend: on top of the data).
struct Scene {
    area: Area,
    below: Vec<Shape>,
    data: Vec<Shape>,
    above: Vec<Shape>,
}

fn layout(plot: &Plot) -> Scene {
    let all_points = || plot.series.iter().flat_map(|s| finite(&s.points));
    let x = Axis::new(plot.x_range, all_points().map(|p| p.0));
    let y = Axis::new(plot.y_range, all_points().map(|p| p.1));
    let mut scene = Scene {
        area: plot_area(&x, &y),
        below: Vec::new(),
        data: Vec::new(),
        above: Vec::new(),
    };
    scene.axes(plot, &x, &y);
    for (i, series) in plot.series.iter().enumerate() {
        scene.series(series, PALETTE[i % PALETTE.len()], &x, &y);
    }
    scene.legend(plot);
    scene
}

/// The plot area: the left margin fits the y label and the widest y tick label, the right
/// margin half the last x tick label (which is centred on its tick).
fn plot_area(x: &Axis, y: &Axis) -> Area {
    let widest_y = y
        .ticks
        .iter()
        .map(|t| text_width(&t.label))
        .fold(0.0, f64::max);
    let last_x = x.ticks.last().map_or(0.0, |t| text_width(&t.label));
    Area {
        // y label, a space, the tick labels, their gap and the ticks.
        left: snap(Y_LABEL_X + TEXT_H / 2.0 + 2.0 * GAP + widest_y + GAP + TICK_LEN),
        top: 40.5,
        right: snap(WIDTH as f64 - (last_x / 2.0 + GAP).max(20.0)),
        bottom: snap(HEIGHT as f64 - 60.0),
    }
}

impl Scene {
    /// Grid, frame, ticks, tick labels, axis labels and title.
    fn axes(&mut self, plot: &Plot, x: &Axis, y: &Axis) {
        let a = self.area;
        for t in &x.ticks {
            let px = snap(a.left + x.frac(t.value) * (a.right - a.left));
            self.below.push(line((px, a.top), (px, a.bottom), GRID));
            let below_axis = a.bottom + TICK_LEN;
            self.above
                .push(line((px, a.bottom), (px, below_axis), BLACK));
            let label_y = below_axis + GAP + TEXT_H / 2.0;
            self.above
                .push(text((px, label_y), &t.label, Anchor::Middle));
        }
        for t in &y.ticks {
            let py = snap(a.bottom - y.frac(t.value) * (a.bottom - a.top));
            self.below.push(line((a.left, py), (a.right, py), GRID));
            let left_of_axis = a.left - TICK_LEN;
            self.above
                .push(line((left_of_axis, py), (a.left, py), BLACK));
            let label_x = left_of_axis - GAP;
            self.above.push(text((label_x, py), &t.label, Anchor::End));
        }
        self.above.push(Shape::Rect {
            area: a,
            fill: None,
            stroke: BLACK,
        });
        // The title centred on the image, in the top margin; the x label in the bottom one.
        let title_at = (WIDTH as f64 / 2.0, 20.0);
        self.above.push(text(title_at, &plot.title, Anchor::Middle));
        let x_label_at = (0.5 * (a.left + a.right), HEIGHT as f64 - 18.0);
        self.above
            .push(text(x_label_at, &plot.x_label, Anchor::Middle));
        self.above.push(Shape::Text {
            at: (Y_LABEL_X, 0.5 * (a.top + a.bottom)),
            text: plot.y_label.clone(),
            anchor: Anchor::Middle,
            vertical: true,
        });
    }

    /// The line and/or dots (on top) of one series.
    fn series(&mut self, series: &Series, color: Color, x: &Axis, y: &Axis) {
        let points: Vec<Pt> = finite(&series.points)
            .map(|p| self.area.to_px(p, x, y))
            .collect();
        if series.style.has_line() && points.len() >= 2 {
            self.data.push(Shape::Polyline {
                points: points.clone(),
                width: LINE_W,
                color,
            });
        }
        if series.style.has_markers() {
            self.data
                .extend(points.into_iter().map(|centre| Shape::Dot {
                    centre,
                    radius: MARKER_R,
                    color,
                }));
        }
    }

    /// A boxed legend, one row per labelled series, in the corner where it hides the least.
    fn legend(&mut self, plot: &Plot) {
        let entries: Vec<(usize, &Series)> = plot
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.label.is_empty())
            .collect();
        if entries.is_empty() {
            return;
        }
        let widest = entries
            .iter()
            .map(|(_, s)| text_width(&s.label))
            .fold(0.0, f64::max);
        // Whole numbers, so that the box edges stay on pixel centres.
        let width = (widest + LEGEND_SAMPLE + 3.0 * LEGEND_PAD).round();
        let height = entries.len() as f64 * LEGEND_ROW + LEGEND_PAD;
        let area = self.legend_corner(width, height);
        self.above.push(Shape::Rect {
            area,
            fill: Some(WHITE),
            stroke: LEGEND_EDGE,
        });
        for (row, (i, series)) in entries.into_iter().enumerate() {
            let y = area.top + 0.5 * LEGEND_PAD + (row as f64 + 0.5) * LEGEND_ROW;
            let (x0, x1) = (
                area.left + LEGEND_PAD,
                area.left + LEGEND_PAD + LEGEND_SAMPLE,
            );
            let color = PALETTE[i % PALETTE.len()];
            if series.style.has_line() {
                self.above.push(Shape::Line {
                    a: (x0, y),
                    b: (x1, y),
                    width: LINE_W,
                    color,
                });
            }
            if series.style.has_markers() {
                self.above.push(Shape::Dot {
                    centre: (0.5 * (x0 + x1), y),
                    radius: MARKER_R,
                    color,
                });
            }
            self.above
                .push(text((x1 + LEGEND_PAD, y), &series.label, Anchor::Start));
        }
    }

    /// The corner of the plot area for a `width × height` legend box that covers the fewest
    /// data segments and dots; on a tie, the first of top right, top left, bottom right,
    /// bottom left.
    fn legend_corner(&self, width: f64, height: f64) -> Area {
        let a = self.area.grow(-10.0);
        [
            (a.right - width, a.top),
            (a.left, a.top),
            (a.right - width, a.bottom - height),
            (a.left, a.bottom - height),
        ]
        .into_iter()
        .map(|(left, top)| Area {
            left,
            top,
            right: left + width,
            bottom: top + height,
        })
        .min_by_key(|&corner| self.data_inside(corner))
        .expect("four corners")
    }

    /// How many data segments and dots lie at least partly inside `area`.
    fn data_inside(&self, area: Area) -> usize {
        let count = |shape: &Shape| match shape {
            Shape::Polyline { points, .. } => points
                .windows(2)
                .filter(|pair| clip_segment(pair[0], pair[1], area).is_some())
                .count(),
            Shape::Dot { centre, .. } => usize::from(area.contains(*centre)),
            _ => 0,
        };
        self.data.iter().map(count).sum()
    }
}

// ---------------------------------------------------------------------------------------------
// SVG

fn svg(scene: &Scene) -> String {
    let a = scene.area;
    let mut out = format!(
        concat!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n",
            "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{w}\" ",
            "height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"monospace\" ",
            "font-size=\"{fs}\">\n",
            "<defs><clipPath id=\"plot-area\"><rect x=\"{x:.1}\" y=\"{y:.1}\" ",
            "width=\"{cw:.1}\" height=\"{ch:.1}\"/></clipPath></defs>\n",
            "<rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n",
        ),
        w = WIDTH,
        h = HEIGHT,
        fs = SVG_FONT_SIZE,
        x = a.left,
        y = a.top,
        cw = a.right - a.left,
        ch = a.bottom - a.top,
    );
    let lines = |shapes: &[Shape]| -> String { shapes.iter().map(svg_shape).collect() };
    out += &lines(&scene.below);
    out += "<g clip-path=\"url(#plot-area)\">\n";
    out += &lines(&scene.data);
    out += "</g>\n";
    out += &lines(&scene.above);
    out += "</svg>\n";
    out
}

/// One shape as one line of SVG.
fn svg_shape(shape: &Shape) -> String {
    match shape {
        Shape::Line { a, b, width, color } => format!(
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{}\" \
             stroke-width=\"{width}\" stroke-linecap=\"round\"/>\n",
            a.0,
            a.1,
            b.0,
            b.1,
            hex(*color)
        ),
        Shape::Polyline {
            points,
            width,
            color,
        } => {
            let coords: Vec<String> = points
                .iter()
                .map(|(x, y)| format!("{x:.1},{y:.1}"))
                .collect();
            format!(
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\" \
                 stroke-linejoin=\"round\" stroke-linecap=\"round\"/>\n",
                coords.join(" "),
                hex(*color)
            )
        }
        Shape::Dot {
            centre,
            radius,
            color,
        } => format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{radius}\" fill=\"{}\"/>\n",
            centre.0,
            centre.1,
            hex(*color)
        ),
        Shape::Rect { area, fill, stroke } => format!(
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{}\" \
             stroke=\"{}\" stroke-width=\"1\"/>\n",
            area.left,
            area.top,
            area.right - area.left,
            area.bottom - area.top,
            fill.map_or("none".to_string(), hex),
            hex(*stroke)
        ),
        Shape::Text {
            at,
            text,
            anchor,
            vertical,
        } => {
            let anchor = match anchor {
                Anchor::Start => "start",
                Anchor::Middle => "middle",
                Anchor::End => "end",
            };
            // SVG places text by its baseline, half the cap height below the middle.
            let baseline = TEXT_H / 2.0;
            let place = if *vertical {
                format!(
                    "transform=\"translate({:.1},{:.1}) rotate(-90)\" y=\"{baseline}\"",
                    at.0, at.1
                )
            } else {
                format!("x=\"{:.1}\" y=\"{:.1}\"", at.0, at.1 + baseline)
            };
            format!(
                "<text {place} text-anchor=\"{anchor}\">{}</text>\n",
                xml_escape(text)
            )
        }
    }
}

fn hex([r, g, b]: Color) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

// ---------------------------------------------------------------------------------------------
// PNG

fn raster(scene: &Scene) -> RgbImage {
    let mut canvas = Canvas {
        image: RgbImage::from_pixel(WIDTH, HEIGHT, Rgb(WHITE)),
        clip: Area::IMAGE,
    };
    scene.below.iter().for_each(|s| canvas.draw(s));
    canvas.clip = scene.area;
    scene.data.iter().for_each(|s| canvas.draw(s));
    canvas.clip = Area::IMAGE;
    scene.above.iter().for_each(|s| canvas.draw(s));
    canvas.image
}

/// An image being drawn on, antialiased, with pixels outside `clip` left alone.
struct Canvas {
    image: RgbImage,
    /// Pixels whose centres lie outside are not drawn.
    clip: Area,
}

impl Canvas {
    fn draw(&mut self, shape: &Shape) {
        match shape {
            Shape::Line { a, b, width, color } => self.segment(*a, *b, *width, *color),
            Shape::Polyline {
                points,
                width,
                color,
            } => {
                for pair in points.windows(2) {
                    self.segment(pair[0], pair[1], *width, *color);
                }
            }
            Shape::Dot {
                centre,
                radius,
                color,
            } => self.dot(*centre, *radius, *color),
            Shape::Rect { area, fill, stroke } => self.rect(*area, *fill, *stroke),
            Shape::Text {
                at,
                text,
                anchor,
                vertical,
            } => self.text(*at, text, *anchor, *vertical),
        }
    }

    /// Mix `color` into pixel (x, y) with weight `coverage` (clamped to 0..1).
    fn blend(&mut self, x: i64, y: i64, color: Color, coverage: f64) {
        let coverage = coverage.min(1.0);
        if coverage <= 0.0 || !self.clip.contains((x as f64 + 0.5, y as f64 + 0.5)) {
            return;
        }
        let (Ok(x), Ok(y)) = (u32::try_from(x), u32::try_from(y)) else {
            return;
        };
        let Some(pixel) = self.image.get_pixel_mut_checked(x, y) else {
            return;
        };
        for (c, &target) in pixel.0.iter_mut().zip(&color) {
            *c = (*c as f64 + (target as f64 - *c as f64) * coverage).round() as u8;
        }
    }

    /// A segment `width` px wide with round caps. Pixels are visited along the longer axis of
    /// the segment, across its thickness only, and shaded by their distance to it.
    fn segment(&mut self, a: Pt, b: Pt, width: f64, color: Color) {
        let r = 0.5 * width;
        // Clipping first bounds the loops whatever the coordinates; the margin keeps the
        // caps of the clipped ends out of sight.
        let Some((a, b)) = clip_segment(a, b, self.clip.grow(width + 2.0)) else {
            return;
        };
        let steep = (b.1 - a.1).abs() > (b.0 - a.0).abs();
        // (u, v): u along the longer axis, v across it.
        let swap = |p: Pt| if steep { (p.1, p.0) } else { p };
        let (ua, va) = swap(a);
        let (ub, vb) = swap(b);
        let slope = if ub != ua { (vb - va) / (ub - ua) } else { 0.0 };
        // Half-thickness measured along v, plus one pixel of antialiasing.
        let reach = r * (1.0 + slope * slope).sqrt() + 1.5;
        let (u_min, u_max) = (ua.min(ub), ua.max(ub));
        for u in (u_min - r - 1.0).floor() as i64..=(u_max + r + 1.0).ceil() as i64 {
            let v_mid = va + slope * ((u as f64 + 0.5).clamp(u_min, u_max) - ua);
            for v in (v_mid - reach).floor() as i64..=(v_mid + reach).ceil() as i64 {
                let (x, y) = if steep { (v, u) } else { (u, v) };
                let d = distance_to_segment((x as f64 + 0.5, y as f64 + 0.5), a, b);
                self.blend(x, y, color, r + 0.5 - d);
            }
        }
    }

    fn dot(&mut self, centre: Pt, radius: f64, color: Color) {
        let span = |c: f64| (c - radius - 1.0).floor() as i64..=(c + radius + 1.0).ceil() as i64;
        for y in span(centre.1) {
            for x in span(centre.0) {
                let d = (x as f64 + 0.5 - centre.0).hypot(y as f64 + 0.5 - centre.1);
                self.blend(x, y, color, radius + 0.5 - d);
            }
        }
    }

    fn rect(&mut self, area: Area, fill: Option<Color>, stroke: Color) {
        if let Some(fill) = fill {
            for y in area.top.floor() as i64..=area.bottom.ceil() as i64 {
                for x in area.left.floor() as i64..=area.right.ceil() as i64 {
                    if area.contains((x as f64 + 0.5, y as f64 + 0.5)) {
                        self.blend(x, y, fill, 1.0);
                    }
                }
            }
        }
        let corners = [
            (area.left, area.top),
            (area.right, area.top),
            (area.right, area.bottom),
            (area.left, area.bottom),
        ];
        for i in 0..4 {
            self.segment(corners[i], corners[(i + 1) % 4], 1.0, stroke);
        }
    }

    /// Text in the bitmap font.
    fn text(&mut self, at: Pt, text: &str, anchor: Anchor, vertical: bool) {
        let width = text_width(text) as i64;
        let shift = match anchor {
            Anchor::Start => 0,
            Anchor::Middle => -width / 2,
            Anchor::End => -width,
        };
        let (ox, oy) = (at.0.round() as i64, at.1.round() as i64);
        for (along, down) in text_pixels(text) {
            let (along, across) = (along + shift, down - TEXT_H as i64 / 2);
            // Vertical text runs upwards, the tops of its letters facing left.
            let (x, y) = if vertical {
                (ox + across, oy - along)
            } else {
                (ox + along, oy + across)
            };
            self.blend(x, y, BLACK, 1.0);
        }
    }
}

/// The pixels of `text` in the bitmap font, as (along, down) offsets from its top left corner;
/// each font pixel is a FONT_SCALE × FONT_SCALE block.
fn text_pixels(text: &str) -> impl Iterator<Item = (i64, i64)> + '_ {
    let font_pixels = text.chars().enumerate().flat_map(|(i, c)| {
        let rows = glyph(c);
        (0..7).flat_map(move |row| {
            (0..5)
                .filter(move |col| (rows[row] >> (4 - col)) & 1 == 1)
                .map(move |col| (i as i64 * CHAR_W as i64 + col * FONT_SCALE, row as i64))
        })
    });
    font_pixels.flat_map(|(x, row)| {
        (0..FONT_SCALE * FONT_SCALE)
            .map(move |k| (x + k % FONT_SCALE, row * FONT_SCALE + k / FONT_SCALE))
    })
}

/// The part of segment a–b inside `area` (Liang–Barsky), or `None` if it misses it.
fn clip_segment(a: Pt, b: Pt, area: Area) -> Option<(Pt, Pt)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let edges = [
        (-dx, a.0 - area.left),
        (dx, area.right - a.0),
        (-dy, a.1 - area.top),
        (dy, area.bottom - a.1),
    ];
    for (p, q) in edges {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p < 0.0 {
            t0 = t0.max(q / p);
        } else {
            t1 = t1.min(q / p);
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

fn distance_to_segment(p: Pt, a: Pt, b: Pt) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

// ---------------------------------------------------------------------------------------------
// Bitmap font: 5×7 glyphs, one row per byte (top first, bit 4 = leftmost column). Lower-case
// descenders are folded into the 7 rows. Characters without a glyph print as '?'.

fn glyph(c: char) -> [u8; 7] {
    GLYPHS
        .iter()
        .find(|(g, _)| *g == c)
        .map_or(UNKNOWN, |(_, rows)| *rows)
}

const UNKNOWN: [u8; 7] = [
    0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100,
];

#[rustfmt::skip]
const GLYPHS: &[(char, [u8; 7])] = &[
    ('0', [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110]),
    ('1', [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('2', [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111]),
    ('3', [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110]),
    ('4', [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010]),
    ('5', [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110]),
    ('6', [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110]),
    ('7', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000]),
    ('8', [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110]),
    ('9', [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100]),
    ('A', [0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('B', [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110]),
    ('C', [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110]),
    ('D', [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100]),
    ('E', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111]),
    ('F', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('G', [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111]),
    ('H', [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('I', [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('J', [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100]),
    ('K', [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001]),
    ('L', [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111]),
    ('M', [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001]),
    ('N', [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001]),
    ('O', [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('P', [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('Q', [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101]),
    ('R', [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001]),
    ('S', [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110]),
    ('T', [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100]),
    ('U', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('V', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100]),
    ('W', [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010]),
    ('X', [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001]),
    ('Y', [0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100]),
    ('Z', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111]),
    ('a', [0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111]),
    ('b', [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110]),
    ('c', [0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110]),
    ('d', [0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111]),
    ('e', [0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110]),
    ('f', [0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000]),
    ('g', [0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110]),
    ('h', [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001]),
    ('i', [0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('j', [0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b10010, 0b01100]),
    ('k', [0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010]),
    ('l', [0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('m', [0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001]),
    ('n', [0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001]),
    ('o', [0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('p', [0b00000, 0b00000, 0b11110, 0b10001, 0b11110, 0b10000, 0b10000]),
    ('q', [0b00000, 0b00000, 0b01101, 0b10011, 0b01111, 0b00001, 0b00001]),
    ('r', [0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000]),
    ('s', [0b00000, 0b00000, 0b01110, 0b10000, 0b01110, 0b00001, 0b11110]),
    ('t', [0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110]),
    ('u', [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101]),
    ('v', [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100]),
    ('w', [0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010]),
    ('x', [0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001]),
    ('y', [0b00000, 0b00000, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110]),
    ('z', [0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111]),
    (' ', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000]),
    ('.', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100]),
    (',', [0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000]),
    (':', [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000]),
    ('-', [0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000]),
    ('+', [0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000]),
    ('=', [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000]),
    ('_', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111]),
    ('(', [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010]),
    (')', [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000]),
    ('/', [0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000]),
    ('%', [0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011]),
    ('?', UNKNOWN),
];

#[cfg(test)]
mod tests {
    use super::*;

    fn values(ticks: &[Tick]) -> Vec<f64> {
        ticks.iter().map(|t| t.value).collect()
    }

    fn labels(ticks: &[Tick]) -> Vec<&str> {
        ticks.iter().map(|t| t.label.as_str()).collect()
    }

    fn assert_close(got: &[f64], want: &[f64]) {
        assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "{got:?} vs {want:?}"
            );
        }
    }

    fn series(label: &str, points: Vec<Pt>, style: Style) -> Series {
        Series {
            label: label.to_string(),
            points,
            style,
        }
    }

    fn decode(plot: &Plot) -> RgbImage {
        let image = ::image::load_from_memory(&plot.to_png_bytes()).unwrap();
        assert_eq!((image.width(), image.height()), (WIDTH, HEIGHT));
        image.to_rgb8()
    }

    #[test]
    fn nice_ticks_for_unit_range() {
        let ticks = nice_ticks(0.0, 1.0);
        assert_close(&values(&ticks), &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        assert_eq!(labels(&ticks), ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        // The fitted range of data on 0..1 keeps the same ticks.
        assert_eq!(nice_ticks(-0.05, 1.05), ticks);
    }

    #[test]
    fn nice_ticks_for_awkward_and_small_ranges() {
        let ticks = nice_ticks(0.0, 0.37);
        assert_close(&values(&ticks), &[0.0, 0.1, 0.2, 0.3]);
        assert_eq!(labels(&ticks), ["0.0", "0.1", "0.2", "0.3"]);

        let ticks = nice_ticks(1e-3, 5e-3);
        assert_close(&values(&ticks), &[1e-3, 2e-3, 3e-3, 4e-3, 5e-3]);
        assert_eq!(
            labels(&ticks),
            ["0.001", "0.002", "0.003", "0.004", "0.005"]
        );

        let ticks = nice_ticks(-2.5e-5, 2.6e-5);
        assert_eq!(labels(&ticks), ["-2e-5", "-1e-5", "0", "1e-5", "2e-5"]);
        assert_eq!(
            labels(&nice_ticks(0.0, 3e6)),
            ["0", "5e5", "1e6", "1.5e6", "2e6", "2.5e6", "3e6"]
        );
        assert_eq!(
            labels(&nice_ticks(0.0, 250.0)),
            ["0", "50", "100", "150", "200", "250"]
        );
    }

    #[test]
    fn ranges_fit_the_data_and_survive_degenerate_input() {
        assert_eq!(usable_range(2.0, 1.0), (1.0, 2.0));
        assert_eq!(usable_range(0.0, 0.0), (-1.0, 1.0));
        assert_close(
            &[usable_range(5.0, 5.0).0, usable_range(5.0, 5.0).1],
            &[4.5, 5.5],
        );
        assert_eq!(usable_range(f64::NAN, f64::INFINITY), (0.0, 1.0));
        assert_eq!(usable_range(f64::NAN, 3.0), (0.0, 1.0));
        assert_eq!(fitted_range(std::iter::empty()), (-0.05, 1.05));
        assert_close(
            &[
                fitted_range([0.0, 2.0].into_iter()).0,
                fitted_range([0.0, 2.0].into_iter()).1,
            ],
            &[-0.1, 2.1],
        );
    }

    #[test]
    fn svg_has_one_polyline_per_line_series_and_escaped_labels() {
        let plot = Plot {
            title: "Relative permeability <drainage>".to_string(),
            x_label: "S_w".to_string(),
            y_label: "k_r & \"ratio\"".to_string(),
            series: vec![
                series(
                    "k_rw",
                    vec![(0.2, 0.0), (0.5, 0.1), (0.8, 0.4)],
                    Style::Line,
                ),
                series(
                    "k_ro",
                    vec![(0.2, 0.9), (0.5, 0.3), (0.8, 0.0)],
                    Style::LineMarkers,
                ),
                series("lab <data>", vec![(0.3, 0.05), (0.6, 0.2)], Style::Markers),
            ],
            ..Plot::default()
        };
        let svg = plot.to_svg();
        assert!(svg.starts_with("<?xml"), "{svg}");
        assert!(svg.contains("version=\"1.1\" width=\"640\" height=\"480\""));
        assert!(svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<polyline").count(), 2);
        // Three markers of LineMarkers and two of Markers, plus one legend dot each.
        assert_eq!(svg.matches("<circle").count(), 7);
        assert!(svg.contains(">Relative permeability &lt;drainage&gt;</text>"));
        assert!(svg.contains(">k_r &amp; &quot;ratio&quot;</text>"));
        assert!(svg.contains(">lab &lt;data&gt;</text>"));
        assert!(!svg.contains("<drainage>") && !svg.contains("<data>"));
        assert!(svg.contains(&hex(PALETTE[0])) && svg.contains(&hex(PALETTE[2])));
    }

    #[test]
    fn png_is_640x480_and_shows_the_first_series_colour() {
        let plot = Plot {
            title: "Recovery".to_string(),
            x_label: "t (s)".to_string(),
            y_label: "RF".to_string(),
            series: vec![series(
                "oil",
                vec![(0.0, 0.0), (1.0, 0.5), (2.0, 0.6)],
                Style::Line,
            )],
            ..Plot::default()
        };
        let image = decode(&plot);
        let first = Rgb(PALETTE[0]);
        let coloured = image.pixels().filter(|&&p| p == first).count();
        assert!(coloured > 100, "{coloured} pixels of the series colour");
        assert!(image.pixels().any(|&p| p == Rgb(BLACK)), "no frame or text");
    }

    #[test]
    fn empty_and_degenerate_plots_do_not_panic() {
        let empty = Plot::default();
        assert!(empty.to_svg().contains("</svg>"));
        decode(&empty);

        let degenerate = Plot {
            x_range: Some((1.0, 1.0)),
            y_range: Some((f64::NAN, 3.0)),
            series: vec![
                series("none", Vec::new(), Style::LineMarkers),
                series("one", vec![(1.0, 1.0)], Style::Line),
                series("far", vec![(-1e300, 0.0), (1e300, 1e300)], Style::Line),
            ],
            ..Plot::default()
        };
        assert!(degenerate.to_svg().contains("</svg>"));
        decode(&degenerate);
    }

    #[test]
    fn non_finite_points_are_skipped() {
        let plot = Plot {
            series: vec![series(
                "s",
                vec![
                    (0.0, 0.0),
                    (f64::NAN, 1.0),
                    (1.0, f64::INFINITY),
                    (2.0, 2.0),
                ],
                Style::LineMarkers,
            )],
            ..Plot::default()
        };
        let svg = plot.to_svg();
        assert!(
            !svg.to_lowercase().contains("nan") && !svg.contains("inf"),
            "{svg}"
        );
        let polyline = svg.lines().find(|l| l.starts_with("<polyline")).unwrap();
        let points = polyline.split('"').nth(1).unwrap();
        assert_eq!(points.split(' ').count(), 2, "{polyline}");
        // Two data markers and the legend's.
        assert_eq!(svg.matches("<circle").count(), 3);
        decode(&plot);
    }

    #[test]
    fn legend_avoids_the_data() {
        let diagonal = (0..=10).map(|i| (i as f64, i as f64)).collect();
        let plot = Plot {
            series: vec![series("rising", diagonal, Style::Line)],
            ..Plot::default()
        };
        let scene = layout(&plot);
        let legend = scene.above.iter().find_map(|s| match s {
            Shape::Rect {
                area,
                fill: Some(_),
                ..
            } => Some(*area),
            _ => None,
        });
        // The line runs through the top right corner, so the legend goes top left.
        let legend = legend.unwrap();
        assert_eq!(
            (legend.left, legend.top),
            (scene.area.left + 10.0, scene.area.top + 10.0)
        );
    }

    #[test]
    fn write_plot_writes_both_files() {
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("kr.drainage");
        let plot = Plot {
            series: vec![series("a", vec![(0.0, 1.0), (1.0, 0.0)], Style::Line)],
            ..Plot::default()
        };
        write_plot(&plot, &stem).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("kr.drainage.svg")).unwrap();
        assert_eq!(svg, plot.to_svg());
        let png = std::fs::read(dir.path().join("kr.drainage.png")).unwrap();
        assert_eq!(png, plot.to_png_bytes());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            2,
            "temporary files left"
        );
    }
}
