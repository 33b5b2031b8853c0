//! Workspace figures: the arm at a few instants, and the arm as an animation.

use super::{
    AXIS_DESC_SIZE, Chart2d, Entry, FigureError, GRID_BOLD, GRID_LIGHT, Key, Marker, NOTE_SIZE,
    Plot, TICK_SIZE, check_at_least, check_extent, check_nonempty, check_points, check_values,
    create_parent, draw_legend, draw_marker, ensure_font, font, mix, square_chart, tick_label,
    tick_step, titled, with_ext,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// The most frames [`arm_animation`] accepts; subsample longer simulations.
pub const MAX_ANIMATION_FRAMES: usize = 400;

/// Colour of the first (earliest) snapshot.
const ARM_LIGHT: RGBColor = RGBColor(179, 205, 236);
/// Colour of the last snapshot.
const ARM_DARK: RGBColor = RGBColor(8, 48, 107);
/// Tool path colour.
const PATH_COLOR: RGBColor = RGBColor(255, 127, 14);
/// Target colour.
const TARGET_COLOR: RGBColor = RGBColor(214, 39, 40);
/// Constraint surface colour.
const SURFACE_COLOR: RGBColor = RGBColor(44, 160, 44);
/// At most this many snapshots are listed one by one in the legend.
const LEGEND_SNAPSHOTS: usize = 8;

/// The data shared by the snapshot figure and the animation.
struct Scene<'a> {
    snapshots: &'a [Vec<[f64; 2]>],
    tool_path: &'a [[f64; 2]],
    target: [f64; 2],
    surface: Option<&'a [[f64; 2]]>,
    extent: f64,
}

impl Scene<'_> {
    fn validate(&self) -> Result<(), FigureError> {
        check_nonempty("snapshots", self.snapshots)?;
        for (i, s) in self.snapshots.iter().enumerate() {
            check_at_least("snapshot", s, 2)?;
            if s.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
                return Err(FigureError::NonFinite {
                    what: "snapshots",
                    index: i,
                });
            }
        }
        check_points("tool_path", self.tool_path)?;
        check_points("target", &[self.target])?;
        if let Some(surface) = self.surface {
            check_at_least("surface", surface, 2)?;
            check_points("surface", surface)?;
        }
        check_extent(self.extent)
    }

    /// The workspace chart: `[-extent, extent]²`, equal aspect, axes in metres.
    fn chart<'a, DB>(
        &self,
        area: &'a DrawingArea<DB, Shift>,
        tick: f64,
        desc: f64,
        fine_grid: bool,
    ) -> Result<Chart2d<'a, DB>, FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let e = self.extent;
        let (xl, yl) = (
            (tick * 1.6 + desc * 2.2) as u32,
            (tick * 3.6 + desc * 1.8) as u32,
        );
        let mut chart = square_chart(area, -e..e, -e..e, xl, yl)?;
        chart
            .configure_mesh()
            .x_desc("x [m]")
            .y_desc("y [m]")
            .axis_desc_style(font(desc))
            .label_style(font(tick))
            .x_label_formatter(&|v| tick_label(*v, tick_step(-e, e, 9)))
            .y_label_formatter(&|v| tick_label(*v, tick_step(-e, e, 9)))
            .bold_line_style(GRID_BOLD)
            .light_line_style(if fine_grid {
                GRID_LIGHT.into()
            } else {
                ShapeStyle::from(TRANSPARENT)
            })
            .x_labels(9)
            .y_labels(9)
            .draw()?;
        Ok(chart)
    }

    /// The constraint surface, dashed.
    fn draw_surface<DB>(&self, chart: &mut Chart2d<'_, DB>, width: u32) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        if let Some(surface) = self.surface {
            chart.draw_series(DashedLineSeries::new(
                surface.iter().map(|p| (p[0], p[1])),
                10,
                6,
                SURFACE_COLOR.stroke_width(width),
            ))?;
        }
        Ok(())
    }

    /// The tool path up to (and including) index `upto`.
    fn draw_path<DB>(
        &self,
        chart: &mut Chart2d<'_, DB>,
        upto: usize,
        width: u32,
    ) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let n = (upto + 1).min(self.tool_path.len());
        if n >= 2 {
            chart.draw_series(LineSeries::new(
                self.tool_path[..n].iter().map(|p| (p[0], p[1])),
                PATH_COLOR.stroke_width(width),
            ))?;
        }
        Ok(())
    }

    fn draw_target<DB>(&self, chart: &Chart2d<'_, DB>, size: i32) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        draw_marker(
            chart.plotting_area(),
            (self.target[0], self.target[1]),
            Marker::Target,
            size,
            TARGET_COLOR,
        )
    }

    /// The base of the arm (first point of the first snapshot) as a black triangle.
    fn draw_base<DB>(&self, chart: &Chart2d<'_, DB>, size: i32) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        if let Some(base) = self.snapshots.first().and_then(|s| s.first()) {
            draw_marker(
                chart.plotting_area(),
                (base[0], base[1]),
                Marker::Triangle,
                size,
                RGBColor(40, 40, 40),
            )?;
        }
        Ok(())
    }
}

/// Draws one arm configuration: links as thick lines, joints as rings, the tool as a disc.
fn draw_arm<DB>(
    chart: &mut Chart2d<'_, DB>,
    joints: &[[f64; 2]],
    color: RGBColor,
    width: u32,
    joint_radius: i32,
) -> Result<(), FigureError>
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
{
    chart.draw_series(LineSeries::new(
        joints.iter().map(|p| (p[0], p[1])),
        color.stroke_width(width),
    ))?;
    let last = joints.len().saturating_sub(1);
    for (i, p) in joints.iter().enumerate() {
        let at = (p[0], p[1]);
        if i == last {
            chart.draw_series(std::iter::once(Circle::new(
                at,
                joint_radius,
                color.filled(),
            )))?;
        } else {
            chart.draw_series(std::iter::once(Circle::new(
                at,
                joint_radius,
                WHITE.filled(),
            )))?;
            chart.draw_series(std::iter::once(Circle::new(
                at,
                joint_radius,
                color.stroke_width(2),
            )))?;
        }
    }
    Ok(())
}

/// Colour of snapshot `i` of `n`: light for early, dark for late.
fn snapshot_color(i: usize, n: usize) -> RGBColor {
    if n <= 1 {
        ARM_DARK
    } else {
        mix(ARM_LIGHT, ARM_DARK, i as f64 / (n - 1) as f64)
    }
}

/// Formats a time with a precision that suits its magnitude.
fn format_time(t: f64) -> String {
    let a = t.abs();
    let s = if a >= 100.0 {
        format!("{t:.0}")
    } else if a >= 10.0 {
        format!("{t:.1}")
    } else {
        format!("{t:.2}")
    };
    s.replace('-', "−")
}

struct Snapshots<'a> {
    title: &'a str,
    times: &'a [f64],
    scene: Scene<'a>,
}

impl Plot for Snapshots<'_> {
    fn size(&self) -> (u32, u32) {
        (940, 760)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let (plot_area, legend_area) = body.split_horizontally(700);
        let scene = &self.scene;
        let mut chart = scene.chart(&plot_area, TICK_SIZE, AXIS_DESC_SIZE, true)?;
        scene.draw_surface(&mut chart, 2)?;
        scene.draw_path(&mut chart, scene.tool_path.len(), 2)?;
        let n = scene.snapshots.len();
        for (i, s) in scene.snapshots.iter().enumerate() {
            draw_arm(&mut chart, s, snapshot_color(i, n), 4, 5)?;
        }
        scene.draw_base(&chart, 8)?;
        scene.draw_target(&chart, 6)?;

        let mut entries = Vec::new();
        let listed: Vec<usize> = if n <= LEGEND_SNAPSHOTS {
            (0..n).collect()
        } else {
            let k = LEGEND_SNAPSHOTS - 1;
            let mut v: Vec<usize> = (0..=k).map(|j| j * (n - 1) / k).collect();
            v.dedup();
            v
        };
        for &i in &listed {
            entries.push(Entry::new(
                Key::Line {
                    color: snapshot_color(i, n),
                    width: 4,
                },
                format!("arm, t = {} s", format_time(self.times[i])),
            ));
        }
        if listed.len() < n {
            entries.push(Entry::new(
                Key::Note,
                format!("({n} snapshots, light → dark)"),
            ));
        }
        if scene.tool_path.len() >= 2 {
            entries.push(Entry::new(
                Key::Line {
                    color: PATH_COLOR,
                    width: 2,
                },
                "tool path",
            ));
        }
        entries.push(Entry::new(
            Key::Point {
                marker: Marker::Target,
                color: TARGET_COLOR,
            },
            "target",
        ));
        if scene.surface.is_some() {
            entries.push(Entry::new(
                Key::Dashed {
                    color: SURFACE_COLOR,
                    width: 2,
                },
                "constraint surface",
            ));
        }
        entries.push(Entry::new(
            Key::Point {
                marker: Marker::Triangle,
                color: RGBColor(40, 40, 40),
            },
            "base",
        ));
        draw_legend(&legend_area, 12, None, &entries)
    }
}

/// Draws the arm at a few instants in the workspace and writes `out.svg` and `out.png`.
///
/// - `snapshots[i]` is the arm at time `snapshot_times[i]`: the polyline base → joint 2 → … →
///   tool in workspace coordinates (metres), at least two points each. Snapshots are drawn from
///   light (early) to dark (late) in the order given, later ones on top; the legend lists their
///   times (at most eight, evenly chosen, when there are more).
/// - `tool_path` is the tool's trajectory (may be empty: nothing is drawn for it).
/// - `target` is marked with a crosshair; `surface`, if given, is drawn dashed (at least two
///   points; close the curve by repeating the first point).
/// - The view is the square `[-extent, extent]²` centred on the origin with equal aspect;
///   whatever lies outside is clipped.
///
/// # Errors
///
/// [`FigureError::Empty`] / [`FigureError::TooFew`] for no snapshots, a snapshot or surface with
/// fewer than two points; [`FigureError::LengthMismatch`] when `snapshot_times` does not match
/// `snapshots`; [`FigureError::NonFinite`] for NaN or infinite coordinates or times;
/// [`FigureError::InvalidParameter`] for a non-positive `extent` or an unusable `out`;
/// [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
#[allow(clippy::too_many_arguments)]
pub fn arm_snapshots(
    out: &Path,
    title: &str,
    snapshots: &[Vec<[f64; 2]>],
    snapshot_times: &[f64],
    tool_path: &[[f64; 2]],
    target: [f64; 2],
    surface: Option<&[[f64; 2]]>,
    extent: f64,
) -> Result<(), FigureError> {
    let scene = Scene {
        snapshots,
        tool_path,
        target,
        surface,
        extent,
    };
    scene.validate()?;
    if snapshot_times.len() != snapshots.len() {
        return Err(FigureError::LengthMismatch {
            what: "snapshot_times",
            expected: snapshots.len(),
            found: snapshot_times.len(),
        });
    }
    check_values("snapshot_times", snapshot_times)?;
    super::render(
        out,
        &Snapshots {
            title,
            times: snapshot_times,
            scene,
        },
    )
}

/// Writes `out.gif`: an animation of the arm, one frame per snapshot.
///
/// Each frame shows the workspace `[-extent, extent]²` (equal aspect, 480 × 480 pixels), the
/// constraint `surface` if given (dashed), the `target`, the tool path drawn up to the frame's
/// instant, and the arm on top. When `tool_path` has as many points as there are snapshots,
/// frame `i` shows `tool_path[..=i]`; otherwise the path is shown up to the proportional index
/// `round(i (m − 1) / (n − 1))` for `m` path points and `n` frames. The animation loops;
/// `frame_delay_ms` is the display time of each frame (GIF stores it in hundredths of a second).
///
/// Keep the file small by subsampling: at most [`MAX_ANIMATION_FRAMES`] frames are accepted,
/// and about 100 are plenty.
///
/// # Errors
///
/// As [`arm_snapshots`], plus [`FigureError::TooManyFrames`], and
/// [`FigureError::InvalidParameter`] for a `frame_delay_ms` outside `10..=655_000`.
pub fn arm_animation(
    out: &Path,
    snapshots: &[Vec<[f64; 2]>],
    tool_path: &[[f64; 2]],
    target: [f64; 2],
    surface: Option<&[[f64; 2]]>,
    extent: f64,
    frame_delay_ms: u32,
) -> Result<(), FigureError> {
    let scene = Scene {
        snapshots,
        tool_path,
        target,
        surface,
        extent,
    };
    scene.validate()?;
    if snapshots.len() > MAX_ANIMATION_FRAMES {
        return Err(FigureError::TooManyFrames {
            frames: snapshots.len(),
            max: MAX_ANIMATION_FRAMES,
        });
    }
    if !(10..=655_000).contains(&frame_delay_ms) {
        return Err(FigureError::InvalidParameter {
            what: "frame_delay_ms",
            reason: format!("must be in 10..=655000 ms, got {frame_delay_ms}"),
        });
    }
    ensure_font()?;
    let gif_path = with_ext(out, "gif")?;
    create_parent(&gif_path)?;

    let backend = BitMapBackend::gif(&gif_path, (480, 480), frame_delay_ms)
        .map_err(|e| FigureError::Drawing(format!("{}: {e}", gif_path.display())))?;
    let root = super::raster(backend)?.into_drawing_area();
    let n = snapshots.len();
    let m = tool_path.len();
    for (i, snapshot) in snapshots.iter().enumerate() {
        root.fill(&WHITE)?;
        let mut chart = scene.chart(&root, 12.0, 14.0, false)?;
        scene.draw_surface(&mut chart, 2)?;
        let upto = if m == n || n == 1 {
            i.min(m.saturating_sub(1))
        } else {
            ((i * (m.saturating_sub(1))) as f64 / (n - 1) as f64).round() as usize
        };
        scene.draw_path(&mut chart, upto, 2)?;
        scene.draw_target(&chart, 5)?;
        draw_arm(&mut chart, snapshot, RGBColor(8, 48, 107), 4, 4)?;
        scene.draw_base(&chart, 7)?;
        chart.plotting_area().strip_coord_spec().draw(&Text::new(
            format!("frame {}/{n}", i + 1),
            (8, 8),
            font(NOTE_SIZE).pos(Pos::new(HPos::Left, VPos::Top)),
        ))?;
        root.present()
            .map_err(|e| FigureError::Drawing(format!("{}: {e}", gif_path.display())))?;
    }
    Ok(())
}
