//! Figures: stacked panels of time series sharing the x axis, each with a frame, ticks, grid lines,
//! a y label and a legend. The layout is computed once as a list of [`Shape`]s in pixel coordinates;
//! [`Figure::to_svg`] and [`Figure::to_png`] only render that list, so both files show the same
//! picture. Long series are reduced to the per-pixel-column envelope (first, min, max, last), which
//! keeps every spike visible while the files stay small.

use super::raster::{Canvas, Rgb};
use super::{Traces, font};
use std::fmt::Write as _;

/// Which traces go into which panel. An empty `panels` list means one panel per trace.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FigureSpec {
    pub title: String,
    pub panels: Vec<PanelSpec>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct PanelSpec {
    /// The y-axis label (for instance `"v (mV)"`).
    pub y_label: String,
    /// Names of the traces drawn in this panel.
    pub columns: Vec<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Panel {
    pub y_label: String,
    pub series: Vec<Series>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub panels: Vec<Panel>,
    /// Total width in pixels.
    pub width: usize,
    /// Height of one panel's plot area in pixels.
    pub panel_height: usize,
}

/// A figure's content borrowed rather than owned: what the drawing reads. A run's figure is drawn
/// from one of these made straight from its traces ([`View::from_traces`]), without copying the
/// series the way [`Figure::from_traces`] does.
pub(crate) struct View<'a> {
    title: &'a str,
    x_label: &'a str,
    panels: Vec<PanelView<'a>>,
    width: usize,
    panel_height: usize,
}

struct PanelView<'a> {
    y_label: &'a str,
    series: Vec<SeriesView<'a>>,
}

struct SeriesView<'a> {
    name: &'a str,
    x: &'a [f64],
    y: &'a [f64],
}

const DEFAULT_WIDTH: usize = 1000;
const DEFAULT_PANEL_HEIGHT: usize = 170;

/// Horizontal placement of a text relative to its anchor point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

/// One drawing primitive, in pixels (origin top-left, y down).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Rect {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        fill: Rgb,
    },
    Line {
        x0: f64,
        y0: f64,
        x1: f64,
        y1: f64,
        width: f64,
        color: Rgb,
    },
    Polyline {
        points: Vec<(f64, f64)>,
        width: f64,
        color: Rgb,
        clip: (f64, f64, f64, f64),
    },
    /// Text centred vertically on `y`; `vertical` reads bottom to top, centred on (x, y).
    Text {
        x: f64,
        y: f64,
        text: String,
        scale: usize,
        anchor: Anchor,
        vertical: bool,
        color: Rgb,
    },
}

const PALETTE: [Rgb; 8] = [
    Rgb(31, 119, 180),
    Rgb(214, 39, 40),
    Rgb(44, 160, 44),
    Rgb(148, 103, 189),
    Rgb(255, 127, 14),
    Rgb(23, 190, 207),
    Rgb(140, 86, 75),
    Rgb(127, 127, 127),
];
const WHITE: Rgb = Rgb(255, 255, 255);
const BLACK: Rgb = Rgb(0, 0, 0);
const GRID: Rgb = Rgb(225, 225, 225);
const MARGIN_LEFT: f64 = 130.0;
const MARGIN_RIGHT: f64 = 190.0;
const MARGIN_TOP: f64 = 50.0;
const MARGIN_BOTTOM: f64 = 70.0;
const PANEL_GAP: f64 = 30.0;
/// Font scale of labels in the PNG (the bitmap font is 5×7 pixels at scale 1).
const LABEL_SCALE: usize = 2;
const TITLE_SCALE: usize = 3;

/// `label` as one line when it fits in `room` pixels at the label scale, else as two, split at the
/// space that makes the longer half shortest (a label without a space stays one line).
fn y_label_lines(label: &str, room: usize) -> Vec<String> {
    let width = |t: &str| super::font::text_width(t) * LABEL_SCALE;
    if width(label) <= room {
        return vec![label.to_string()];
    }
    // ties go to the later space: `joint position` / `(rad)` keeps the unit on a line of its own
    let spaces: Vec<usize> = label.match_indices(' ').map(|(i, _)| i).rev().collect();
    let split = (spaces.into_iter())
        .map(|i| (label[..i].trim_end(), label[i + 1..].trim_start()))
        .min_by_key(|(a, b)| width(a).max(width(b)));
    match split {
        Some((a, b)) => vec![a.to_string(), b.to_string()],
        None => vec![label.to_string()],
    }
}

impl Figure {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>) -> Figure {
        Figure {
            title: title.into(),
            x_label: x_label.into(),
            panels: Vec::new(),
            width: DEFAULT_WIDTH,
            panel_height: DEFAULT_PANEL_HEIGHT,
        }
    }

    /// The figure of a run: the traces named by `spec` against t, or one panel per trace.
    /// Names in `spec` that are not traces are skipped (the figure is a convenience, not a check).
    pub fn from_traces(traces: &Traces, spec: &FigureSpec) -> Figure {
        let mut fig = Figure::new(spec.title.clone(), "t (ms)");
        let series = |name: &str| {
            traces.column(name).map(|y| Series {
                name: name.to_string(),
                x: traces.t.clone(),
                y: y.to_vec(),
            })
        };
        if spec.panels.is_empty() {
            for name in &traces.names {
                fig.panels.push(Panel {
                    y_label: name.clone(),
                    series: series(name).into_iter().collect(),
                });
            }
        } else {
            for p in &spec.panels {
                let s: Vec<Series> = p.columns.iter().filter_map(|n| series(n)).collect();
                if !s.is_empty() {
                    fig.panels.push(Panel {
                        y_label: p.y_label.clone(),
                        series: s,
                    });
                }
            }
        }
        fig
    }

    /// Total height in pixels.
    pub fn height(&self) -> usize {
        figure_height(self.panels.len(), self.panel_height)
    }

    /// The figure borrowed, for drawing.
    fn view(&self) -> View<'_> {
        View {
            title: &self.title,
            x_label: &self.x_label,
            panels: self
                .panels
                .iter()
                .map(|p| PanelView {
                    y_label: &p.y_label,
                    series: p
                        .series
                        .iter()
                        .map(|s| SeriesView {
                            name: &s.name,
                            x: &s.x,
                            y: &s.y,
                        })
                        .collect(),
                })
                .collect(),
            width: self.width,
            panel_height: self.panel_height,
        }
    }

    /// The picture as primitives in pixel coordinates.
    pub fn shapes(&self) -> Vec<Shape> {
        self.view().shapes()
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        let view = self.view();
        view.svg_of(&view.shapes())
    }

    /// The figure rasterised with sinew's own line drawing and bitmap font, as PNG bytes.
    pub fn to_png(&self) -> std::io::Result<Vec<u8>> {
        let view = self.view();
        view.png_of(&view.shapes())
    }
}

/// Total height in pixels of a figure with `panels` panels.
fn figure_height(panels: usize, panel_height: usize) -> usize {
    let n = panels.max(1) as f64;
    (MARGIN_TOP + MARGIN_BOTTOM + n * panel_height as f64 + (n - 1.0) * PANEL_GAP) as usize
}

impl<'a> View<'a> {
    /// [`Figure::from_traces`] without the copies: the same panels and series, borrowed.
    pub(crate) fn from_traces(traces: &'a Traces, spec: &'a FigureSpec) -> View<'a> {
        let series = |name: &'a str| {
            traces.column(name).map(|y| SeriesView {
                name,
                x: &traces.t,
                y,
            })
        };
        let mut panels = Vec::new();
        if spec.panels.is_empty() {
            for name in &traces.names {
                panels.push(PanelView {
                    y_label: name,
                    series: series(name).into_iter().collect(),
                });
            }
        } else {
            for p in &spec.panels {
                let s: Vec<SeriesView> = p.columns.iter().filter_map(|n| series(n)).collect();
                if !s.is_empty() {
                    panels.push(PanelView {
                        y_label: &p.y_label,
                        series: s,
                    });
                }
            }
        }
        View {
            title: &spec.title,
            x_label: "t (ms)",
            panels,
            width: DEFAULT_WIDTH,
            panel_height: DEFAULT_PANEL_HEIGHT,
        }
    }

    fn height(&self) -> usize {
        figure_height(self.panels.len(), self.panel_height)
    }

    /// The picture as primitives in pixel coordinates.
    pub(crate) fn shapes(&self) -> Vec<Shape> {
        let (w, h) = (self.width as f64, self.height() as f64);
        let mut out = vec![Shape::Rect {
            x: 0.0,
            y: 0.0,
            w,
            h,
            fill: WHITE,
        }];
        let plot_x0 = MARGIN_LEFT;
        // Room for the longest legend entry: line, gap, then the name.
        let longest_name = self
            .panels
            .iter()
            .flat_map(|p| &p.series)
            .map(|s| super::font::text_width(s.name) * LABEL_SCALE)
            .max()
            .unwrap_or(0) as f64;
        let plot_x1 = w - MARGIN_RIGHT.max(longest_name + 56.0);
        out.push(text(
            w / 2.0,
            MARGIN_TOP / 2.0,
            self.title,
            TITLE_SCALE,
            Anchor::Middle,
        ));

        let (xlo, xhi) = padded_range(
            self.panels.iter().flat_map(|p| &p.series).flat_map(|s| s.x),
            0.0,
        );
        let xticks = nice_ticks(xlo, xhi, 8);
        let to_px = |x: f64| plot_x0 + (x - xlo) / (xhi - xlo) * (plot_x1 - plot_x0);
        let mut colour = 0usize;
        let npanels = self.panels.len();
        for (k, panel) in self.panels.iter().enumerate() {
            let y0 = MARGIN_TOP + k as f64 * (self.panel_height as f64 + PANEL_GAP);
            let y1 = y0 + self.panel_height as f64;
            let (ylo, yhi) = padded_range(panel.series.iter().flat_map(|s| s.y), 0.05);
            let yticks = nice_ticks(ylo, yhi, 5);
            let to_py = |y: f64| y1 - (y - ylo) / (yhi - ylo) * (y1 - y0);
            // grid and ticks
            for &t in &xticks {
                let px = to_px(t);
                out.push(line(px, y0, px, y1, 1.0, GRID));
                out.push(line(px, y1, px, y1 + 5.0, 1.0, BLACK));
                if k + 1 == npanels {
                    out.push(text(
                        px,
                        y1 + 16.0,
                        &tick_label(t, &xticks),
                        LABEL_SCALE,
                        Anchor::Middle,
                    ));
                }
            }
            for &t in &yticks {
                let py = to_py(t);
                out.push(line(plot_x0, py, plot_x1, py, 1.0, GRID));
                out.push(line(plot_x0 - 5.0, py, plot_x0, py, 1.0, BLACK));
                out.push(text(
                    plot_x0 - 9.0,
                    py,
                    &tick_label(t, &yticks),
                    LABEL_SCALE,
                    Anchor::End,
                ));
            }
            // data
            let clip = (plot_x0, y0, plot_x1, y1);
            for (j, s) in panel.series.iter().enumerate() {
                let color = PALETTE[colour % PALETTE.len()];
                colour += 1;
                let n = s.x.len().min(s.y.len());
                out.push(Shape::Polyline {
                    points: envelope_by(n, |i| (to_px(s.x[i]), to_py(s.y[i]))),
                    width: 1.6,
                    color,
                    clip,
                });
                // legend entry to the right of the panel
                let ly = y0 + 12.0 + j as f64 * 20.0;
                out.push(line(plot_x1 + 12.0, ly, plot_x1 + 36.0, ly, 2.5, color));
                out.push(text(plot_x1 + 42.0, ly, s.name, LABEL_SCALE, Anchor::Start));
            }
            // frame
            for (a, b, c, d) in [
                (plot_x0, y0, plot_x1, y0),
                (plot_x0, y1, plot_x1, y1),
                (plot_x0, y0, plot_x0, y1),
                (plot_x1, y0, plot_x1, y1),
            ] {
                out.push(line(a, b, c, d, 1.0, BLACK));
            }
            // a label longer than its panel is tall goes on two lines, so that it does not run
            // into the next panel's
            let lines = y_label_lines(panel.y_label, (y1 - y0) as usize);
            for (k, part) in lines.iter().enumerate() {
                let x = if lines.len() == 1 {
                    14.0
                } else {
                    6.0 + 16.0 * k as f64
                };
                out.push(Shape::Text {
                    x,
                    y: (y0 + y1) / 2.0,
                    text: part.clone(),
                    scale: LABEL_SCALE,
                    anchor: Anchor::Middle,
                    vertical: true,
                    color: BLACK,
                });
            }
        }
        let bottom =
            MARGIN_TOP + npanels.max(1) as f64 * (self.panel_height as f64 + PANEL_GAP) - PANEL_GAP;
        out.push(text(
            (plot_x0 + plot_x1) / 2.0,
            bottom + 46.0,
            self.x_label,
            LABEL_SCALE,
            Anchor::Middle,
        ));
        out
    }

    /// The SVG document of `shapes`, this figure's [`View::shapes`].
    pub(crate) fn svg_of(&self, shapes: &[Shape]) -> String {
        let (w, h) = (self.width, self.height());
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif">"#
        );
        let mut clip_ids: Vec<(f64, f64, f64, f64)> = Vec::new();
        for shape in shapes.iter().cloned() {
            match shape {
                Shape::Rect { x, y, w, h, fill } => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x}" y="{y}" width="{w}" height="{h}" fill="{}"/>"#,
                        hex(fill)
                    );
                }
                Shape::Line {
                    x0,
                    y0,
                    x1,
                    y1,
                    width,
                    color,
                } => {
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x0:.2}" y1="{y0:.2}" x2="{x1:.2}" y2="{y1:.2}" stroke="{}" stroke-width="{width}"/>"#,
                        hex(color)
                    );
                }
                Shape::Polyline {
                    points,
                    width,
                    color,
                    clip,
                } => {
                    let id = match clip_ids.iter().position(|c| *c == clip) {
                        Some(i) => i,
                        None => {
                            clip_ids.push(clip);
                            let i = clip_ids.len() - 1;
                            let _ = writeln!(
                                s,
                                r#"<clipPath id="clip{i}"><rect x="{}" y="{}" width="{}" height="{}"/></clipPath>"#,
                                clip.0,
                                clip.1,
                                clip.2 - clip.0,
                                clip.3 - clip.1
                            );
                            i
                        }
                    };
                    // a non-finite value breaks the line into several polylines
                    for run in points.split(|p| !(p.0.is_finite() && p.1.is_finite())) {
                        if run.is_empty() {
                            continue;
                        }
                        let _ = write!(
                            s,
                            r#"<polyline clip-path="url(#clip{id})" fill="none" stroke="{}" stroke-width="{width}" stroke-linejoin="round" points=""#,
                            hex(color)
                        );
                        for (i, (x, y)) in run.iter().enumerate() {
                            let sep = if i == 0 { "" } else { " " };
                            let _ = write!(s, "{sep}{x:.2},{y:.2}");
                        }
                        s.push_str("\"/>\n");
                    }
                }
                Shape::Text {
                    x,
                    y,
                    text,
                    scale,
                    anchor,
                    vertical,
                    color,
                } => {
                    let size = 8 * scale;
                    let anchor = match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    };
                    let rotate = if vertical {
                        format!(r#" transform="rotate(-90 {x} {y})""#)
                    } else {
                        String::new()
                    };
                    let _ = writeln!(
                        s,
                        r#"<text x="{x:.2}" y="{y:.2}" font-size="{size}" text-anchor="{anchor}" dominant-baseline="middle" fill="{}"{rotate}>{}</text>"#,
                        hex(color),
                        xml_escape(&text)
                    );
                }
            }
        }
        s.push_str("</svg>\n");
        s
    }

    /// `shapes`, this figure's [`View::shapes`], rasterised with sinew's own line drawing and bitmap
    /// font, as PNG bytes.
    pub(crate) fn png_of(&self, shapes: &[Shape]) -> std::io::Result<Vec<u8>> {
        let mut canvas = Canvas::new(self.width, self.height(), WHITE);
        for shape in shapes.iter().cloned() {
            match shape {
                Shape::Rect { x, y, w, h, fill } => canvas.fill_rect(
                    x.round() as i64,
                    y.round() as i64,
                    (x + w).round() as i64,
                    (y + h).round() as i64,
                    fill,
                ),
                Shape::Line {
                    x0,
                    y0,
                    x1,
                    y1,
                    width,
                    color,
                } => {
                    // axis-parallel 1-px lines land on pixel centres so they stay crisp
                    let snap = |v: f64| if width <= 1.0 { v.floor() + 0.5 } else { v };
                    let all = (0, 0, i64::MAX, i64::MAX);
                    canvas.polyline(
                        &[(snap(x0), snap(y0)), (snap(x1), snap(y1))],
                        width,
                        color,
                        all,
                    )
                }
                Shape::Polyline {
                    points,
                    width,
                    color,
                    clip,
                } => {
                    let clip = (
                        clip.0.floor() as i64,
                        clip.1.floor() as i64,
                        clip.2.ceil() as i64,
                        clip.3.ceil() as i64,
                    );
                    canvas.polyline(&points, width, color, clip)
                }
                Shape::Text {
                    x,
                    y,
                    text,
                    scale,
                    anchor,
                    vertical,
                    color,
                } => {
                    let len = (font::text_width(&text) * scale) as f64;
                    let thick = (font::HEIGHT * scale) as f64;
                    if vertical {
                        canvas.text_vertical(
                            (x - thick / 2.0).round() as i64,
                            (y - len / 2.0).round() as i64,
                            &text,
                            scale,
                            color,
                        );
                    } else {
                        let left = match anchor {
                            Anchor::Start => x,
                            Anchor::Middle => x - len / 2.0,
                            Anchor::End => x - len,
                        };
                        canvas.text(
                            left.round() as i64,
                            (y - thick / 2.0).round() as i64,
                            &text,
                            scale,
                            color,
                        );
                    }
                }
            }
        }
        canvas.to_png()
    }
}

fn text(x: f64, y: f64, s: &str, scale: usize, anchor: Anchor) -> Shape {
    Shape::Text {
        x,
        y,
        text: s.to_string(),
        scale,
        anchor,
        vertical: false,
        color: BLACK,
    }
}

fn line(x0: f64, y0: f64, x1: f64, y1: f64, width: f64, color: Rgb) -> Shape {
    Shape::Line {
        x0,
        y0,
        x1,
        y1,
        width,
        color,
    }
}

fn hex(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The range of the finite values, widened by `pad` of its span on each side; a constant or empty
/// series gets a unit range around its value.
pub fn padded_range<'a>(values: impl Iterator<Item = &'a f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    let span = hi - lo;
    (lo - pad * span, hi + pad * span)
}

/// Round tick positions (1, 2 or 5 times a power of ten apart) inside [lo, hi], about `target` of
/// them; a tick within 1e-9 of a step outside an end counts as inside (a rounding error short).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Vec::new();
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    // a range that ends a rounding error short of a tick keeps it (t ends at 299.9999999998641
    // for tstop 300, as NEURON's t does)
    let slack = 1e-9;
    let first = (lo / step - slack).ceil() as i64;
    let last = (hi / step + slack).floor() as i64;
    (first..=last)
        .map(|i| i as f64 * step)
        .map(|v| if v.abs() < step * 1e-9 { 0.0 } else { v })
        .collect()
}

/// A tick label with just enough decimals to tell neighbouring ticks apart.
pub fn tick_label(v: f64, ticks: &[f64]) -> String {
    let step = if ticks.len() >= 2 {
        (ticks[1] - ticks[0]).abs()
    } else {
        v.abs().max(1.0)
    };
    let big = ticks.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    if big >= 1e6 || (big > 0.0 && big < 1e-3) {
        return format!("{v:.1e}");
    }
    // the fewest decimals that write the step exactly (0.025 needs 3)
    let decimals = (0..10usize)
        .find(|&d| {
            let scaled = step * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(10);
    format!("{v:.decimals$}")
}

/// Reduces a polyline to at most four points per pixel column (first, min, max, last, in that
/// order of occurrence) once it has more points than the figure has columns to show them.
pub fn envelope(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    envelope_by(points.len(), |i| points[i])
}

/// [`envelope`] of the `n` points `point(0)`, ..., `point(n - 1)`, each computed once and only the
/// kept ones stored. A run of points is the points in one pixel column (the same `x.floor()`) whose
/// `y` are all finite or all not; a point whose `x` is NaN is a run of its own.
fn envelope_by(n: usize, point: impl Fn(usize) -> (f64, f64)) -> Vec<(f64, f64)> {
    if n < 2000 {
        return (0..n).map(point).collect();
    }
    let mut out = Vec::new();
    let mut i = 0;
    let mut first = point(0);
    while i < n {
        let col = first.0.floor();
        let finite = first.1.is_finite();
        // (index, point) of the run's minimum, maximum and last point
        let (mut min, mut max, mut last) = ((i, first), (i, first), (i, first));
        let mut next = None;
        let mut j = i + 1;
        while j < n {
            let p = point(j);
            if !(p.0.floor() == col && p.1.is_finite() == finite) {
                next = Some(p);
                break;
            }
            if p.1 < min.1.1 {
                min = (j, p);
            }
            if p.1 > max.1.1 {
                max = (j, p);
            }
            last = (j, p);
            j += 1;
        }
        let mut keep = [(i, first), min, max, last];
        keep.sort_unstable_by_key(|k| k.0);
        let mut prev = None;
        for (k, p) in keep {
            if prev != Some(k) {
                out.push(p);
                prev = Some(k);
            }
        }
        i = j;
        match next {
            Some(p) => first = p,
            None => break,
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::y_label_lines;

    #[test]
    fn a_y_label_longer_than_its_panel_goes_on_two_lines() {
        // 20 chars at 6 px each, scale 2: 238 px
        assert_eq!(
            y_label_lines("joint position (rad)", 240),
            ["joint position (rad)"]
        );
        assert_eq!(
            y_label_lines("joint position (rad)", 200),
            ["joint position", "(rad)"]
        );
        assert_eq!(
            y_label_lines("tendon length (m) of the arm", 200),
            ["tendon length", "(m) of the arm"]
        );
        assert_eq!(
            y_label_lines("averyveryverylonglabel", 10),
            ["averyveryverylonglabel"]
        );
    }
}
