//! Figures of the two-link planar arm simulations, drawn with [`plotters`].
//!
//! Every function takes plain data (slices of `f64`, points as `[f64; 2]`) and writes files:
//!
//! | function | what it draws | files |
//! | --- | --- | --- |
//! | [`arm_snapshots`] | the arm at a few instants in the workspace, tool path, target, surface | `out.svg`, `out.png` |
//! | [`arm_animation`] | the arm moving, the tool path drawn up to each frame | `out.gif` |
//! | [`torus_donut`] | a joint-space trajectory on the torus embedded in 3-D | `out.svg`, `out.png` |
//! | [`flat_torus`] | the same trajectory on the square `[-π, π)²` with the singular set | `out.svg`, `out.png` |
//! | [`time_series`] | quantities (energies, errors) against time, optionally on a log axis | `out.svg`, `out.png` |
//! | [`basin_map`] | a grid of basin labels over `(θ₁, θ₂)` as a coloured image | `out.svg`, `out.png` |
//! | [`sphere_charts`] | a path on the unit sphere coloured by the chart of an atlas it is in | `out.svg`, `out.png` |
//! | [`orbit_plane`] | orbits in a plane about a central mass, with its horizon and photon sphere | `out.svg`, `out.png` |
//! | [`success_rate`] | a sweep's success rate against one parameter | `out.svg`, `out.png` |
//! | [`histogram`] | the distribution of a quantity over a sweep (settling times) | `out.svg`, `out.png` |
//!
//! `out` is a path *without* extension; the extension is appended (so `figs/arm.v2` writes
//! `figs/arm.v2.svg`). Missing parent directories are created.
//!
//! All text is set in DejaVu Sans, which is embedded in the library (see
//! `assets/fonts/LICENSE-DejaVu`) and registered with plotters as the `sans-serif` family on
//! first use, so no system font configuration is needed. SVG files name the `sans-serif` family
//! and leave the glyphs to the viewer.
//!
//! Inputs are validated before anything is drawn: empty data, mismatched lengths, non-finite
//! numbers and out-of-range parameters are reported as a [`FigureError`]; the functions do not
//! panic.

mod basin;
mod glyphs;
mod orbits;
mod series;
mod sphere;
mod sweep;
mod torus;
mod workspace;

pub use basin::basin_map;
pub use orbits::{OrbitCircle, orbit_plane};
pub use series::{time_series, time_series_shaded};
pub use sphere::{SphereCircle, sphere_charts};
pub use sweep::{histogram, success_rate};
pub use torus::{flat_torus, torus_donut};
// `EquilibriumMark` is defined below, next to its styles.
pub use workspace::{MAX_ANIMATION_FRAMES, arm_animation, arm_snapshots};

/// Colours, re-exported from plotters so that callers of [`basin_map`] need no direct dependency.
pub use plotters::style::RGBColor;

use covariant_control::equilibria::Kind;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::register_font;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// What can go wrong when drawing a figure.
#[derive(Debug)]
#[non_exhaustive]
pub enum FigureError {
    /// A required input has no entries.
    Empty {
        /// Which input.
        what: &'static str,
    },
    /// An input has fewer entries than the figure needs.
    TooFew {
        /// Which input.
        what: &'static str,
        /// The least number of entries needed.
        min: usize,
        /// The number given.
        found: usize,
    },
    /// Two inputs that must have the same length do not.
    LengthMismatch {
        /// Which input has the wrong length.
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        found: usize,
    },
    /// An input contains NaN or an infinity.
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Index of the first offending entry: the value, the point (for point lists) or the
        /// snapshot (for arm snapshots).
        index: usize,
    },
    /// A scalar parameter is out of range (a non-positive extent, radius or delay, a bad path).
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// A basin-map label has no entry in the class table.
    UnknownClass {
        /// The label found.
        label: u8,
        /// Its row (θ₂ index).
        row: usize,
        /// Its column (θ₁ index).
        col: usize,
        /// The number of classes given.
        classes: usize,
    },
    /// An animation has more frames than [`MAX_ANIMATION_FRAMES`].
    TooManyFrames {
        /// Frames requested.
        frames: usize,
        /// The limit.
        max: usize,
    },
    /// The embedded font could not be registered with plotters.
    Font,
    /// Writing a file failed.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// plotters reported an error while drawing or encoding.
    Drawing(String),
}

impl fmt::Display for FigureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FigureError::Empty { what } => write!(f, "{what} is empty"),
            FigureError::TooFew { what, min, found } => {
                write!(f, "{what} needs at least {min} entries, got {found}")
            }
            FigureError::LengthMismatch {
                what,
                expected,
                found,
            } => write!(f, "{what} must have {expected} entries, got {found}"),
            FigureError::NonFinite { what, index } => {
                write!(f, "{what} has a non-finite value at index {index}")
            }
            FigureError::InvalidParameter { what, reason } => write!(f, "{what}: {reason}"),
            FigureError::UnknownClass {
                label,
                row,
                col,
                classes,
            } => write!(
                f,
                "basin label {label} at row {row}, column {col} has no class (only {classes} given)"
            ),
            FigureError::TooManyFrames { frames, max } => {
                write!(
                    f,
                    "animation has {frames} frames, at most {max} are allowed"
                )
            }
            FigureError::Font => write!(f, "the embedded DejaVu Sans font could not be loaded"),
            FigureError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            FigureError::Drawing(msg) => write!(f, "drawing failed: {msg}"),
        }
    }
}

impl std::error::Error for FigureError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FigureError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for FigureError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        FigureError::Drawing(e.to_string())
    }
}

// ---------------------------------------------------------------------------------------------
// Fonts and styles

/// The font family of all text.
const FONT: &str = "sans-serif";

/// DejaVu Sans, embedded so that text rendering does not depend on fontconfig.
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font as plotters' `sans-serif` family, once per process.
fn ensure_font() -> Result<(), FigureError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok =
        *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok());
    if ok { Ok(()) } else { Err(FigureError::Font) }
}

/// Font sizes in pixels.
const TITLE_SIZE: f64 = 24.0;
const AXIS_DESC_SIZE: f64 = 18.0;
const TICK_SIZE: f64 = 15.0;
const LEGEND_SIZE: f64 = 15.0;
const NOTE_SIZE: f64 = 13.0;

fn font(size: f64) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// Colour of grid lines.
const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);
const GRID_LIGHT: RGBColor = RGBColor(236, 236, 236);

/// Matplotlib's "tab10" palette: distinguishable line colours.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Linear interpolation between two colours, `s` in `[0, 1]`.
fn mix(a: RGBColor, b: RGBColor, s: f64) -> RGBColor {
    let s = s.clamp(0.0, 1.0);
    let c = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * s).round() as u8;
    RGBColor(c(a.0, b.0), c(a.1, b.1), c(a.2, b.2))
}

// ---------------------------------------------------------------------------------------------
// Markers and legends

/// Shapes of point markers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Marker {
    /// Filled disc.
    Disc,
    /// Hollow circle.
    Ring,
    /// Filled square.
    Square,
    /// Filled upward triangle.
    Triangle,
    /// Filled diamond.
    Diamond,
    /// A diagonal cross.
    Cross,
    /// A circle with a cross inside (a target).
    Target,
}

/// Draws a marker of half-size `size` pixels at `at`, in any coordinate system.
fn draw_marker<DB, CT>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    marker: Marker,
    size: i32,
    color: RGBColor,
) -> Result<(), FigureError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
    CT::From: Clone + 'static,
{
    let fill = color.filled();
    let edge = BLACK.stroke_width(1);
    let s = size;
    match marker {
        Marker::Disc => area.draw(
            &(EmptyElement::at(at) + Circle::new((0, 0), s, fill) + Circle::new((0, 0), s, edge)),
        )?,
        Marker::Ring => area.draw(
            &(EmptyElement::at(at)
                + Circle::new((0, 0), s, WHITE.filled())
                + Circle::new((0, 0), s, color.stroke_width(3))),
        )?,
        Marker::Square => area.draw(
            &(EmptyElement::at(at)
                + Rectangle::new([(-s, -s), (s, s)], fill)
                + Rectangle::new([(-s, -s), (s, s)], edge)),
        )?,
        Marker::Triangle => {
            let pts = vec![(0, -s - 1), (s + 1, s), (-s - 1, s)];
            let mut closed = pts.clone();
            closed.push((0, -s - 1));
            area.draw(
                &(EmptyElement::at(at) + Polygon::new(pts, fill) + PathElement::new(closed, edge)),
            )?
        }
        Marker::Diamond => {
            let d = s + 2;
            let pts = vec![(0, -d), (d, 0), (0, d), (-d, 0)];
            let mut closed = pts.clone();
            closed.push((0, -d));
            area.draw(
                &(EmptyElement::at(at) + Polygon::new(pts, fill) + PathElement::new(closed, edge)),
            )?
        }
        Marker::Cross => area.draw(
            &(EmptyElement::at(at)
                + PathElement::new(vec![(-s, -s), (s, s)], color.stroke_width(3))
                + PathElement::new(vec![(-s, s), (s, -s)], color.stroke_width(3))),
        )?,
        Marker::Target => {
            let r = s + 3;
            area.draw(
                &(EmptyElement::at(at)
                    + Circle::new((0, 0), r, color.stroke_width(2))
                    + PathElement::new(vec![(-r - 4, 0), (r + 4, 0)], color.stroke_width(2))
                    + PathElement::new(vec![(0, -r - 4), (0, r + 4)], color.stroke_width(2))
                    + Circle::new((0, 0), 3, color.filled())),
            )?
        }
    }
    Ok(())
}

/// An equilibrium marked on a torus figure: where it is (absolute angles), the library's
/// classification and whether the tool misses the target there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EquilibriumMark {
    /// `(θ₁, θ₂)`, rad.
    pub at: [f64; 2],
    /// Minimum, saddle, maximum or degenerate.
    pub kind: Kind,
    /// Whether `x(q) ≠ x_d` there.
    pub spurious: bool,
}

impl EquilibriumMark {
    /// The legend label: `min at x_d`, `spurious (saddle)`, …
    ///
    /// # Example
    /// ```
    /// use covariant_app::figures::EquilibriumMark;
    /// use covariant_control::equilibria::Kind;
    /// let e = EquilibriumMark { at: [0.0, 0.0], kind: Kind::Saddle(1), spurious: true };
    /// assert_eq!(e.label(), "spurious (saddle)");
    /// ```
    pub fn label(&self) -> String {
        let kind = match self.kind {
            Kind::Minimum => "min",
            Kind::Maximum => "max",
            Kind::Saddle(_) => "saddle",
            Kind::Degenerate => "degenerate",
        };
        if self.spurious {
            format!("spurious ({kind})")
        } else {
            format!("{kind} at x_d")
        }
    }

    /// Marker and colour: spurious equilibria are purple crosses, the others follow the kind.
    fn style(&self) -> (Marker, RGBColor) {
        if self.spurious {
            return (Marker::Cross, RGBColor(148, 103, 189));
        }
        match self.kind {
            Kind::Saddle(_) => (Marker::Triangle, RGBColor(255, 127, 14)),
            Kind::Maximum => (Marker::Square, RGBColor(214, 39, 40)),
            Kind::Minimum => (Marker::Disc, RGBColor(44, 160, 44)),
            Kind::Degenerate => (Marker::Diamond, palette(5)),
        }
    }
}

/// The distinct equilibrium labels in order of first appearance, with their styles.
fn equilibrium_classes(equilibria: &[EquilibriumMark]) -> Vec<(String, Marker, RGBColor)> {
    let mut out: Vec<(String, Marker, RGBColor)> = Vec::new();
    for e in equilibria {
        let label = e.label();
        if !out.iter().any(|(l, _, _)| *l == label) {
            let (m, c) = e.style();
            out.push((label, m, c));
        }
    }
    out
}

/// The symbol of a legend entry.
#[derive(Clone, Debug)]
enum Key {
    /// A line sample.
    Line { color: RGBColor, width: u32 },
    /// A dashed line sample.
    Dashed { color: RGBColor, width: u32 },
    /// A point marker.
    Point { marker: Marker, color: RGBColor },
    /// A filled colour swatch.
    Swatch(RGBColor),
    /// Text only (a note).
    Note,
}

/// One row of a legend.
#[derive(Clone, Debug)]
struct Entry {
    key: Key,
    label: String,
}

impl Entry {
    fn new(key: Key, label: impl Into<String>) -> Self {
        Entry {
            key,
            label: label.into(),
        }
    }
}

/// Draws a framed legend in a side panel: an optional heading, then one row per entry.
///
/// `top` is the pixel offset of the frame from the top of `area` (to align with the plot).
fn draw_legend<DB>(
    area: &DrawingArea<DB, Shift>,
    top: i32,
    heading: Option<&str>,
    entries: &[Entry],
) -> Result<(), FigureError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let row = 26;
    let left = 8;
    let right = w - 10;
    let heading_rows = i32::from(heading.is_some());
    let max_rows = ((h - top - 16) / row - heading_rows).max(1) as usize;
    let shown = entries.len().min(max_rows);
    let truncated = entries.len() - shown;
    let rows = shown as i32 + heading_rows + i32::from(truncated > 0);
    let bottom = top + rows * row + 12;

    area.draw(&Rectangle::new(
        [(left, top), (right, bottom)],
        WHITE.filled(),
    ))?;
    area.draw(&Rectangle::new(
        [(left, top), (right, bottom)],
        RGBColor(160, 160, 160).stroke_width(1),
    ))?;

    let mut y = top + 6 + row / 2;
    let text_left = left + 50;
    let label_style = font(LEGEND_SIZE).pos(Pos::new(HPos::Left, VPos::Center));
    if let Some(heading) = heading {
        area.draw(&Text::new(
            heading.to_string(),
            (left + 10, y),
            label_style.clone(),
        ))?;
        y += row;
    }
    for entry in &entries[..shown] {
        let (x0, x1) = (left + 10, left + 42);
        let xm = (x0 + x1) / 2;
        match entry.key {
            Key::Line { color, width } => {
                area.draw(&PathElement::new(
                    vec![(x0, y), (x1, y)],
                    color.stroke_width(width),
                ))?;
            }
            Key::Dashed { color, width } => {
                for k in 0..3 {
                    let a = x0 + k * 12;
                    area.draw(&PathElement::new(
                        vec![(a, y), ((a + 7).min(x1), y)],
                        color.stroke_width(width),
                    ))?;
                }
            }
            Key::Point { marker, color } => {
                draw_marker(area, (xm, y), marker, 5, color)?;
            }
            Key::Swatch(color) => {
                area.draw(&Rectangle::new(
                    [(x0 + 4, y - 8), (x1 - 4, y + 8)],
                    color.filled(),
                ))?;
                area.draw(&Rectangle::new(
                    [(x0 + 4, y - 8), (x1 - 4, y + 8)],
                    BLACK.stroke_width(1),
                ))?;
            }
            Key::Note => {}
        }
        let x = if matches!(entry.key, Key::Note) {
            left + 10
        } else {
            text_left
        };
        area.draw(&Text::new(entry.label.clone(), (x, y), label_style.clone()))?;
        y += row;
    }
    if truncated > 0 {
        area.draw(&Text::new(
            format!("… and {truncated} more"),
            (left + 10, y),
            label_style,
        ))?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Charts

/// The 2-D chart type used by all planar figures.
type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The chart built by [`square_chart`].
type SquareChart<'a, DB, X, Y> = ChartContext<
    'a,
    DB,
    Cartesian2d<
        <X as plotters::coord::ranged1d::AsRangedCoord>::CoordDescType,
        <Y as plotters::coord::ranged1d::AsRangedCoord>::CoordDescType,
    >,
>;

/// Builds a chart whose plotting area is a pixel square, so equal data ranges give equal aspect.
fn square_chart<'a, DB, X, Y>(
    area: &'a DrawingArea<DB, Shift>,
    x: X,
    y: Y,
    x_label_area: u32,
    y_label_area: u32,
) -> Result<SquareChart<'a, DB, X, Y>, FigureError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    X: plotters::coord::ranged1d::AsRangedCoord,
    Y: plotters::coord::ranged1d::AsRangedCoord,
{
    let margin = 12_i64;
    let (w, h) = area.dim_in_pixel();
    let pw = i64::from(w) - i64::from(y_label_area) - 2 * margin;
    let ph = i64::from(h) - i64::from(x_label_area) - 2 * margin;
    if pw < 50 || ph < 50 {
        return Err(FigureError::InvalidParameter {
            what: "figure size",
            reason: format!("{w}x{h} pixels leave no room for the plot"),
        });
    }
    let (extra_w, extra_h) = if pw > ph { (pw - ph, 0) } else { (0, ph - pw) };
    let m = |v: i64| u32::try_from(v).unwrap_or(0);
    let chart = ChartBuilder::on(area)
        .margin_left(m(margin + extra_w / 2))
        .margin_right(m(margin + extra_w - extra_w / 2))
        .margin_top(m(margin + extra_h / 2))
        .margin_bottom(m(margin + extra_h - extra_h / 2))
        .x_label_area_size(x_label_area)
        .y_label_area_size(y_label_area)
        .build_cartesian_2d(x, y)?;
    Ok(chart)
}

/// A linear `f64` axis with given tick positions (`bold`, labelled) and grid lines (`light`).
///
/// plotters' own `WithKeyPoints` does not work with a label formatter on `f64`, hence this.
#[derive(Clone)]
struct KeyedAxis {
    inner: RangedCoordf64,
    bold: Vec<f64>,
    light: Vec<f64>,
}

impl KeyedAxis {
    fn new(range: std::ops::Range<f64>, bold: Vec<f64>, light: Vec<f64>) -> Self {
        KeyedAxis {
            inner: range.into(),
            bold,
            light,
        }
    }
}

impl Ranged for KeyedAxis {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.bold.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// Tick positions at multiples of π/2 on `[-π, π]`, with grid lines at multiples of π/4.
fn pi_axis() -> KeyedAxis {
    let bold: Vec<f64> = (-2..=2).map(|k| f64::from(k) * PI / 2.0).collect();
    let light: Vec<f64> = (-4..=4).map(|k| f64::from(k) * PI / 4.0).collect();
    KeyedAxis::new(-PI..PI, bold, light)
}

/// Formats an angle that is (close to) a multiple of π/2 as "−π/2", "0", "π", …
fn pi_label(v: f64) -> String {
    let k = (v / (PI / 2.0)).round() as i64;
    if (v - k as f64 * PI / 2.0).abs() > 1e-9 {
        return format!("{v:.2}");
    }
    match k {
        0 => "0".to_string(),
        1 => "π/2".to_string(),
        -1 => "−π/2".to_string(),
        2 => "π".to_string(),
        -2 => "−π".to_string(),
        k if k % 2 == 0 => format!("{}π", k / 2).replace('-', "−"),
        k => format!("{k}π/2").replace('-', "−"),
    }
}

/// Formats a tick value without trailing zeros, with a true minus sign. `step` is the spacing
/// of the axis's ticks (an estimate is enough): a value within `10⁻⁶ step` of zero is round-off
/// of a zero tick and prints as `0`, not `−1.1e-16`.
fn tick_label(v: f64, step: f64) -> String {
    let s = if v == 0.0 || v.abs() <= 1e-6 * step.abs() {
        "0".to_string()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    };
    s.replace('-', "−")
}

/// The tick step of an axis over `lo..hi` with about `labels` ticks, for [`tick_label`].
fn tick_step(lo: f64, hi: f64, labels: usize) -> f64 {
    (hi - lo).abs() / labels.max(1) as f64
}

/// Draws the singular set θ₁ = θ₂ and θ₁ = θ₂ + π (mod 2π) on the square `[-π, π]²`.
fn draw_singular_lines<DB>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<KeyedAxis, KeyedAxis>>,
    color: RGBColor,
) -> Result<(), FigureError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    for segment in singular_segments() {
        chart.draw_series(DashedLineSeries::new(segment, 10, 6, color.stroke_width(2)))?;
    }
    Ok(())
}

/// The singular set of the two-link arm on the square `[-π, π]²` as straight segments
/// `(θ₁, θ₂)`: the lines θ₁ = θ₂ + c + 2πk for c ∈ {0, π}, clipped to the square.
fn singular_segments() -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    for c in [0.0, PI] {
        for k in -2..=2 {
            let offset = c + 2.0 * PI * f64::from(k);
            let lo = (-PI).max(-PI - offset);
            let hi = PI.min(PI - offset);
            if lo < hi - 1e-9 {
                out.push([(lo + offset, lo), (hi + offset, hi)]);
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Output

/// A figure that can be drawn on any plotters backend.
trait Plot {
    /// Canvas size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws on a white canvas.
    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static;
}

/// `out` with `.ext` appended (not substituted).
fn with_ext(out: &Path, ext: &str) -> Result<PathBuf, FigureError> {
    if out.as_os_str().is_empty() || out.file_name().is_none() {
        return Err(FigureError::InvalidParameter {
            what: "out",
            reason: format!("`{}` does not name a file", out.display()),
        });
    }
    let mut s = out.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    Ok(PathBuf::from(s))
}

/// Creates the parent directory of `path` if needed.
fn create_parent(path: &Path) -> Result<(), FigureError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|source| FigureError::Io {
                path: dir.to_path_buf(),
                source,
            })
        }
        _ => Ok(()),
    }
}

/// Draws `plot` into `out.svg` and `out.png`.
fn render<P: Plot>(out: &Path, plot: &P) -> Result<(), FigureError> {
    ensure_font()?;
    let svg_path = with_ext(out, "svg")?;
    let png_path = with_ext(out, "png")?;
    create_parent(&svg_path)?;
    let size = plot.size();

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        plot.draw(&root)?;
        root.present()?;
    }
    std::fs::write(&svg_path, svg).map_err(|source| FigureError::Io {
        path: svg_path.clone(),
        source,
    })?;

    let root = raster(BitMapBackend::new(&png_path, size))?.into_drawing_area();
    root.fill(&WHITE)?;
    plot.draw(&root)?;
    root.present()
        .map_err(|e| FigureError::Drawing(format!("{}: {e}", png_path.display())))?;
    Ok(())
}

/// Wraps a raster backend so that its text is drawn with correctly placed glyphs.
fn raster<B: DrawingBackend>(backend: B) -> Result<glyphs::GlyphFix<B>, FigureError> {
    glyphs::GlyphFix::new(backend).ok_or(FigureError::Font)
}

/// Draws the title centred at the top and returns the area below it.
fn titled<DB>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> Result<DrawingArea<DB, Shift>, FigureError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    let (top, body) = root.split_vertically(46);
    let (w, _) = top.dim_in_pixel();
    top.draw(&Text::new(
        title.to_string(),
        (w as i32 / 2, 26),
        font(TITLE_SIZE).pos(Pos::new(HPos::Center, VPos::Center)),
    ))?;
    Ok(body)
}

// ---------------------------------------------------------------------------------------------
// Validation

/// The range of an axis over data in `[lo, hi]`: padded by 5 % of the span, or by a unit
/// (a tenth of the value) when the span is degenerate. plotters computes an axis's ticks by
/// scaling its span until they are few enough, which never ends for a span that is not a
/// finite number (`[1e308, -1e308]` spans more than `f64::MAX`), so such a range is refused
/// here, where every axis range of the figures is made.
///
/// # Errors
/// [`FigureError::InvalidParameter`] for a padded range whose ends or span are not finite.
pub(crate) fn axis_range(what: &'static str, lo: f64, hi: f64) -> Result<(f64, f64), FigureError> {
    // half-values first, so that a wide span is computed without overflow
    let span = 2.0 * (0.5 * hi - 0.5 * lo);
    let (a, b) = if span > 1e-300 * lo.abs().max(hi.abs()).max(1.0) {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo - d, hi + d)
    };
    if a.is_finite() && b.is_finite() && (b - a).is_finite() && b > a {
        Ok((a, b))
    } else {
        Err(FigureError::InvalidParameter {
            what,
            reason: format!(
                "the values span [{lo:e}, {hi:e}], wider than an axis can be drawn (its span \
                 must be a finite number)"
            ),
        })
    }
}

fn check_points(what: &'static str, points: &[[f64; 2]]) -> Result<(), FigureError> {
    match points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        Some(index) => Err(FigureError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn check_values(what: &'static str, values: &[f64]) -> Result<(), FigureError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(FigureError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn check_nonempty<T>(what: &'static str, items: &[T]) -> Result<(), FigureError> {
    if items.is_empty() {
        Err(FigureError::Empty { what })
    } else {
        Ok(())
    }
}

fn check_at_least<T>(what: &'static str, items: &[T], min: usize) -> Result<(), FigureError> {
    check_nonempty(what, items)?;
    if items.len() < min {
        Err(FigureError::TooFew {
            what,
            min,
            found: items.len(),
        })
    } else {
        Ok(())
    }
}

/// A half-width `extent` of a square view `[-extent, extent]²`: positive, with a finite span.
fn check_extent(extent: f64) -> Result<(), FigureError> {
    check_positive("extent", extent)?;
    if (2.0 * extent).is_finite() {
        Ok(())
    } else {
        Err(FigureError::InvalidParameter {
            what: "extent",
            reason: format!("{extent:e} makes a view wider than an axis can be drawn"),
        })
    }
}

fn check_positive(what: &'static str, v: f64) -> Result<(), FigureError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(FigureError::InvalidParameter {
            what,
            reason: format!("must be positive and finite, got {v}"),
        })
    }
}

fn check_equilibria(equilibria: &[EquilibriumMark]) -> Result<(), FigureError> {
    match equilibria
        .iter()
        .position(|e| !(e.at[0].is_finite() && e.at[1].is_finite()))
    {
        Some(index) => Err(FigureError::NonFinite {
            what: "equilibria",
            index,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pi_labels() {
        assert_eq!(pi_label(-PI), "−π");
        assert_eq!(pi_label(PI / 2.0), "π/2");
        assert_eq!(pi_label(0.0), "0");
        assert_eq!(tick_label(-0.5, 0.1), "−0.5");
        assert_eq!(tick_label(1.25, 0.25), "1.25");
    }

    /// A tick that should be zero but carries round-off (−e + k·step for e = 0.69) prints `0`;
    /// small ticks that are really there keep their value.
    #[test]
    fn tick_labels_snap_round_off_to_zero() {
        let e = 0.69_f64;
        let step = 0.23;
        let ticks: Vec<f64> = (0..7).map(|k| -e + f64::from(k) * step).collect();
        let near_zero = ticks[3];
        assert!(near_zero != 0.0 && near_zero.abs() < 1e-15, "{near_zero}");
        assert_eq!(tick_label(near_zero, step), "0");
        assert_eq!(tick_label(-1.1e-16, tick_step(-0.6, 0.6, 10)), "0");
        assert_eq!(tick_label(2e-4, 1e-4), "2.0e−4");
        assert_eq!(tick_label(-2e-4, 1e-4), "−2.0e−4");
        assert!((tick_step(-0.6, 0.6, 12) - 0.1).abs() < 1e-15);
    }

    #[test]
    fn singular_set_has_three_segments() {
        let s = singular_segments();
        assert_eq!(s.len(), 3);
        for [(a1, a2), (b1, b2)] in s {
            for v in [a1, a2, b1, b2] {
                assert!((-PI - 1e-12..=PI + 1e-12).contains(&v));
            }
        }
    }

    #[test]
    fn extension_is_appended() {
        let p = with_ext(Path::new("a/b.v2"), "svg").unwrap();
        assert_eq!(p, PathBuf::from("a/b.v2.svg"));
        assert!(with_ext(Path::new(""), "svg").is_err());
    }
}
