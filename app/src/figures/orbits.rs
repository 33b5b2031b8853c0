//! Orbits in a plane around a central mass, with circles of given radii about it (a horizon,
//! a photon sphere), on equal axes.

use super::{
    AXIS_DESC_SIZE, Entry, FigureError, GRID_BOLD, GRID_LIGHT, Key, NOTE_SIZE, Plot, TICK_SIZE,
    check_at_least, check_extent, check_nonempty, check_points, check_positive, draw_legend, font,
    palette, square_chart, tick_label, tick_step, titled,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::TAU;
use std::path::Path;

/// A circle about the origin of an orbit figure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCircle<'a> {
    /// Its legend label.
    pub label: &'a str,
    /// Its radius, positive.
    pub radius: f64,
    /// Filled black (a horizon) or dashed grey (e.g. the photon sphere).
    pub filled: bool,
}

struct Orbits<'a> {
    title: &'a str,
    paths: &'a [(&'a str, &'a [[f64; 2]])],
    circles: &'a [OrbitCircle<'a>],
    extent: f64,
    note: &'a str,
}

impl Plot for Orbits<'_> {
    fn size(&self) -> (u32, u32) {
        (1080, 780)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let (body, note_area) = body.split_vertically(body.dim_in_pixel().1 - 30);
        let (plot_area, legend_area) = body.split_horizontally(720);
        let e = self.extent;
        let mut chart = square_chart(&plot_area, -e..e, -e..e, 50, 60)?;
        let step = tick_step(-e, e, 8);
        chart
            .configure_mesh()
            .x_desc("x / M")
            .y_desc("y / M")
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .label_style(font(TICK_SIZE))
            .x_label_formatter(&|v| tick_label(*v, step))
            .y_label_formatter(&|v| tick_label(*v, step))
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .draw()?;
        let circle = |r: f64| -> Vec<(f64, f64)> {
            (0..=360)
                .map(|k| {
                    let (s, c) = (TAU * f64::from(k) / 360.0).sin_cos();
                    (r * c, r * s)
                })
                .collect()
        };
        let dashed = RGBColor(90, 90, 90);
        let mut entries = Vec::new();
        for c in self.circles {
            if c.filled {
                chart.draw_series(std::iter::once(Polygon::new(
                    circle(c.radius),
                    BLACK.filled(),
                )))?;
                entries.push(Entry::new(Key::Swatch(BLACK), c.label));
            } else {
                chart.draw_series(DashedLineSeries::new(
                    circle(c.radius),
                    8,
                    6,
                    dashed.stroke_width(2),
                ))?;
                entries.push(Entry::new(
                    Key::Dashed {
                        color: dashed,
                        width: 2,
                    },
                    c.label,
                ));
            }
        }
        // the paths, clipped to the square (a ray leaves it on both sides)
        let inside = |p: &[f64; 2]| p[0].abs() <= e && p[1].abs() <= e;
        for (i, (label, points)) in self.paths.iter().enumerate() {
            let color = palette(i);
            let mut run: Vec<(f64, f64)> = Vec::new();
            for p in points.iter() {
                if inside(p) {
                    run.push((p[0], p[1]));
                } else if !run.is_empty() {
                    chart.draw_series(LineSeries::new(run.drain(..), color.stroke_width(2)))?;
                }
            }
            if !run.is_empty() {
                chart.draw_series(LineSeries::new(run, color.stroke_width(2)))?;
            }
            entries.push(Entry::new(Key::Line { color, width: 2 }, *label));
        }
        draw_legend(&legend_area, 12, None, &entries)?;
        note_area.draw(&Text::new(
            self.note.to_string(),
            (20, 12),
            font(NOTE_SIZE).pos(Pos::new(HPos::Left, VPos::Center)),
        ))?;
        Ok(())
    }
}

/// Draws orbits in a plane about a central mass at the origin: each path (points `(x, y)`, in
/// units of the mass) as a line in its own colour, clipped to the square `[−extent, extent]²`
/// on equal axes, the circles about the origin (filled black or dashed), a legend and a note
/// under the plot. Writes `out.svg` and `out.png`.
///
/// # Errors
/// [`FigureError`] for no paths, a path of fewer than two points or with a non-finite point,
/// a non-positive extent or radius, or a file that cannot be written.
///
/// # Example
/// ```
/// use covariant_app::figures::{OrbitCircle, orbit_plane};
/// let dir = std::env::temp_dir().join(format!("covariant-orbit-doc-{}", std::process::id()));
/// let circle: Vec<[f64; 2]> = (0..=64).map(|k| {
///     let a = std::f64::consts::TAU * k as f64 / 64.0;
///     [10.0 * a.cos(), 10.0 * a.sin()]
/// }).collect();
/// let horizon = OrbitCircle { label: "horizon r = 2M", radius: 2.0, filled: true };
/// orbit_plane(&dir.join("orbit"), "A circular orbit", &[("r = 10M", &circle)], &[horizon], 12.0, "").unwrap();
/// assert!(dir.join("orbit.svg").exists() && dir.join("orbit.png").exists());
/// std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn orbit_plane(
    out: &Path,
    title: &str,
    paths: &[(&str, &[[f64; 2]])],
    circles: &[OrbitCircle<'_>],
    extent: f64,
    note: &str,
) -> Result<(), FigureError> {
    check_nonempty("paths", paths)?;
    for (_, points) in paths {
        check_at_least("path", points, 2)?;
        check_points("path", points)?;
    }
    check_extent(extent)?;
    for c in circles {
        check_positive("circle radius", c.radius)?;
    }
    super::render(
        out,
        &Orbits {
            title,
            paths,
            circles,
            extent,
            note,
        },
    )
}
