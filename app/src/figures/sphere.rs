//! A path on the unit sphere, coloured by the chart of an atlas it is in.

use super::{
    Entry, FigureError, Key, Marker, NOTE_SIZE, Plot, check_at_least, check_nonempty, draw_legend,
    draw_marker, font, mix, palette, square_chart, titled,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::TAU;
use std::path::Path;

/// A circle on the unit sphere, `{p : |p| = 1, axis · p = height}`, drawn dashed in the colour
/// of chart `chart` (e.g. where that chart is left).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereCircle {
    /// The circle's axis (need not be a unit vector).
    pub axis: [f64; 3],
    /// `axis · p` on the circle, as a fraction of `|axis|`, in `(−1, 1)`.
    pub height: f64,
    /// The chart whose colour it is drawn in.
    pub chart: usize,
}

struct SpherePath<'a> {
    title: &'a str,
    points: &'a [[f64; 3]],
    charts: &'a [usize],
    names: &'a [&'a str],
    circles: &'a [SphereCircle],
    circle_label: &'a str,
    note: &'a str,
}

/// The viewing direction (towards the viewer) and the screen axes: azimuth 60°, elevation 22°.
fn camera() -> [[f64; 3]; 3] {
    let (az, el) = (60f64.to_radians(), 22f64.to_radians());
    let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
    let right = [-az.sin(), az.cos(), 0.0];
    let up = [-el.sin() * az.cos(), -el.sin() * az.sin(), el.cos()];
    [d, right, up]
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Screen position and depth (positive: the front hemisphere) of a point.
fn project(p: &[f64; 3]) -> ((f64, f64), f64) {
    let [d, right, up] = camera();
    ((dot(p, &right), dot(p, &up)), dot(p, &d))
}

/// Points of the circle `axis · p = height` on the unit sphere.
fn circle_points(c: &SphereCircle, n: usize) -> Vec<[f64; 3]> {
    let norm = dot(&c.axis, &c.axis).sqrt();
    let a = c.axis.map(|x| x / norm);
    // an orthonormal pair perpendicular to the axis
    let helper = if a[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let h = dot(&helper, &a);
    let mut u = [0.0; 3];
    for i in 0..3 {
        u[i] = helper[i] - h * a[i];
    }
    let un = dot(&u, &u).sqrt();
    let u = u.map(|x| x / un);
    let w = [
        a[1] * u[2] - a[2] * u[1],
        a[2] * u[0] - a[0] * u[2],
        a[0] * u[1] - a[1] * u[0],
    ];
    let r = (1.0 - c.height * c.height).max(0.0).sqrt();
    (0..=n)
        .map(|k| {
            let s = TAU * k as f64 / n as f64;
            let (sn, cs) = s.sin_cos();
            [0, 1, 2].map(|i| c.height * a[i] + r * (cs * u[i] + sn * w[i]))
        })
        .collect()
}

impl Plot for SpherePath<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 760)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let (body, note_area) = body.split_vertically(body.dim_in_pixel().1 - 30);
        let (plot_area, legend_area) = body.split_horizontally(690);
        let chart = square_chart(&plot_area, -1.12..1.12, -1.12..1.12, 0, 0)?;
        let area = chart.plotting_area().clone();
        let faint = |c: RGBColor| mix(c, WHITE, 0.62);

        // the far hemisphere first: grid and path segments, faint and thin
        let grid = RGBColor(150, 150, 150);
        let mut lines: Vec<(Vec<[f64; 3]>, RGBColor, u32, bool)> = Vec::new();
        for k in 1..6 {
            let z = (f64::from(k) * 30f64.to_radians()).cos();
            lines.push((
                circle_points(
                    &SphereCircle {
                        axis: [0.0, 0.0, 1.0],
                        height: z,
                        chart: 0,
                    },
                    180,
                ),
                grid,
                1,
                false,
            ));
        }
        for k in 0..6 {
            let phi = f64::from(k) * 30f64.to_radians();
            lines.push((
                circle_points(
                    &SphereCircle {
                        axis: [-phi.sin(), phi.cos(), 0.0],
                        height: 0.0,
                        chart: 0,
                    },
                    180,
                ),
                grid,
                1,
                false,
            ));
        }
        for c in self.circles {
            lines.push((circle_points(c, 180), palette(c.chart), 2, true));
        }
        let draw_lines = |front: bool| -> Result<(), FigureError> {
            for (pts, color, width, dashed) in &lines {
                for (k, w) in pts.windows(2).enumerate() {
                    if *dashed && k % 3 == 2 {
                        continue;
                    }
                    let (a, da) = project(&w[0]);
                    let (b, db) = project(&w[1]);
                    if (da + db > 0.0) != front {
                        continue;
                    }
                    let style = if front {
                        color.stroke_width(*width)
                    } else {
                        faint(*color).stroke_width(1)
                    };
                    area.draw(&PathElement::new(vec![a, b], style))?;
                }
            }
            Ok(())
        };
        let draw_path = |front: bool| -> Result<(), FigureError> {
            for (k, w) in self.points.windows(2).enumerate() {
                let (a, da) = project(&w[0]);
                let (b, db) = project(&w[1]);
                if (da + db > 0.0) != front {
                    continue;
                }
                let color = palette(self.charts[k + 1]);
                let style = if front {
                    color.stroke_width(5)
                } else {
                    faint(color).stroke_width(3)
                };
                area.draw(&PathElement::new(vec![a, b], style))?;
            }
            Ok(())
        };
        draw_lines(false)?;
        draw_path(false)?;
        // the sphere: a translucent disc over the far side, and its outline
        let outline: Vec<(f64, f64)> = (0..=240)
            .map(|k| {
                let s = TAU * f64::from(k) / 240.0;
                (s.cos(), s.sin())
            })
            .collect();
        area.draw(&Polygon::new(
            outline.clone(),
            RGBColor(225, 232, 242).mix(0.55).filled(),
        ))?;
        area.draw(&PathElement::new(outline, BLACK.stroke_width(2)))?;
        draw_lines(true)?;
        draw_path(true)?;

        // switches, start, poles
        let mut switches = 0;
        for (k, w) in self.charts.windows(2).enumerate() {
            if w[0] != w[1] {
                switches += 1;
                let (at, depth) = project(&self.points[k + 1]);
                let color = if depth > 0.0 { BLACK } else { faint(BLACK) };
                draw_marker(&area, at, Marker::Diamond, 5, color)?;
            }
        }
        let (start, _) = project(&self.points[0]);
        draw_marker(&area, start, Marker::Ring, 8, palette(self.charts[0]))?;
        for (label, p) in [("N", [0.0, 0.0, 1.0]), ("S", [0.0, 0.0, -1.0])] {
            let (at, depth) = project(&p);
            let color = if depth > 0.0 { BLACK } else { faint(BLACK) };
            area.draw(&(EmptyElement::at(at) + Circle::new((0, 0), 4, color.filled())))?;
            area.draw(
                &(EmptyElement::at(at)
                    + Text::new(
                        label.to_string(),
                        (10, -6),
                        font(18.0)
                            .color(&color)
                            .pos(Pos::new(HPos::Left, VPos::Bottom)),
                    )),
            )?;
        }

        let (nw, _) = note_area.dim_in_pixel();
        note_area.draw(&Text::new(
            self.note.to_string(),
            (nw as i32 / 2, 12),
            font(NOTE_SIZE).pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;

        let mut entries = Vec::new();
        for (i, name) in self.names.iter().enumerate() {
            entries.push(Entry::new(
                Key::Line {
                    color: palette(i),
                    width: 5,
                },
                format!("chart {i}:"),
            ));
            entries.push(Entry::new(Key::Note, format!("   {name}")));
        }
        let mut circle_charts: Vec<usize> = self.circles.iter().map(|c| c.chart).collect();
        circle_charts.sort_unstable();
        circle_charts.dedup();
        for c in circle_charts {
            entries.push(Entry::new(
                Key::Dashed {
                    color: palette(c),
                    width: 2,
                },
                format!("{} {c}", self.circle_label),
            ));
        }
        entries.push(Entry::new(
            Key::Point {
                marker: Marker::Diamond,
                color: BLACK,
            },
            format!("chart switch ({switches})"),
        ));
        entries.push(Entry::new(
            Key::Point {
                marker: Marker::Ring,
                color: palette(self.charts[0]),
            },
            "start",
        ));
        entries.push(Entry::new(Key::Note, "far side drawn faint"));
        draw_legend(&legend_area, 12, None, &entries)
    }
}

/// Draws a path on the unit sphere coloured by the chart each point is in, and writes
/// `out.svg` and `out.png`.
///
/// `points` are points of the unit sphere in `R³` and `charts[k]` the chart of point `k`
/// (an index into `names`, the charts' names for the legend). The sphere is seen in orthographic
/// projection (azimuth 60°, elevation 22°) with a 30° grid of latitudes and meridians about the
/// z axis; the far side shows faintly through it. Each segment takes the colour of the chart of
/// its end point, and every change of chart is marked. `circles` are drawn dashed in the colour
/// of their chart and listed in the legend once per chart, as `circle_label` followed by the
/// chart's number; `note` is printed under the picture.
///
/// # Errors
///
/// [`FigureError::TooFew`] for fewer than two points; [`FigureError::Empty`] for no chart
/// names; [`FigureError::LengthMismatch`] when `charts` and `points` differ in length;
/// [`FigureError::NonFinite`] for a non-finite point; [`FigureError::InvalidParameter`] for a
/// point off the unit sphere (by more than 1e-6), a chart index without a name, or a circle
/// with a zero axis or a height outside `(−1, 1)`; [`FigureError::Io`] /
/// [`FigureError::Drawing`] when writing fails.
#[allow(clippy::too_many_arguments)]
pub fn sphere_charts(
    out: &Path,
    title: &str,
    points: &[[f64; 3]],
    charts: &[usize],
    names: &[&str],
    circles: &[SphereCircle],
    circle_label: &str,
    note: &str,
) -> Result<(), FigureError> {
    check_at_least("points", points, 2)?;
    check_nonempty("names", names)?;
    if charts.len() != points.len() {
        return Err(FigureError::LengthMismatch {
            what: "charts",
            expected: points.len(),
            found: charts.len(),
        });
    }
    if let Some(index) = points.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(FigureError::NonFinite {
            what: "points",
            index,
        });
    }
    if let Some(k) = points
        .iter()
        .position(|p| (dot(p, p).sqrt() - 1.0).abs() > 1e-6)
    {
        return Err(FigureError::InvalidParameter {
            what: "points",
            reason: format!("point {k} is not on the unit sphere"),
        });
    }
    if let Some(c) = charts
        .iter()
        .chain(circles.iter().map(|c| &c.chart))
        .find(|&&c| c >= names.len())
    {
        return Err(FigureError::InvalidParameter {
            what: "charts",
            reason: format!("chart {c} has no name ({} given)", names.len()),
        });
    }
    if let Some(c) = circles.iter().find(|c| {
        !(c.axis.iter().all(|x| x.is_finite())
            && dot(&c.axis, &c.axis) > 0.0
            && c.height.abs() < 1.0)
    }) {
        return Err(FigureError::InvalidParameter {
            what: "circles",
            reason: format!("{c:?} needs a non-zero axis and a height in (-1, 1)"),
        });
    }
    super::render(
        out,
        &SpherePath {
            title,
            points,
            charts,
            names,
            circles,
            circle_label,
            note,
        },
    )
}
