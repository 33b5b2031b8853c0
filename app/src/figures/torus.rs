//! Joint-space figures: the configuration torus of the two-link arm, embedded and flat.

use super::{
    AXIS_DESC_SIZE, Entry, EquilibriumMark, FigureError, GRID_BOLD, GRID_LIGHT, Key, Marker,
    NOTE_SIZE, Plot, TICK_SIZE, check_equilibria, check_nonempty, check_points, check_positive,
    draw_legend, draw_marker, draw_singular_lines, equilibrium_classes, font, mix, pi_axis,
    pi_label, square_chart, titled,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::f64::consts::{PI, TAU};
use std::path::Path;

/// Trajectory colour.
const PATH_COLOR: RGBColor = RGBColor(31, 119, 180);
/// Colour of the reference circles θ₁ = 0 and θ₂ = 0 on the donut.
const REFERENCE_COLOR: RGBColor = RGBColor(60, 60, 60);
/// Singular-set colour.
const SINGULAR_COLOR: RGBColor = RGBColor(90, 90, 90);
/// The donut draws at most this many trajectory points (longer paths are decimated evenly).
const DONUT_MAX_POINTS: usize = 1500;

/// An angle wrapped into `[-π, π)`.
pub(super) fn wrap_angle(a: f64) -> f64 {
    let w = a - TAU * ((a + PI) / TAU).floor();
    if w >= PI { w - TAU } else { w }
}

/// Splits a path of angle pairs into polylines that stay inside the square `[-π, π]²`.
///
/// Consecutive points are joined by the shortest displacement on the torus (each component
/// wrapped into `[-π, π)`); where that crosses an edge of the square the polyline is ended on
/// the edge and resumed on the opposite edge, so no line is drawn across the square.
pub(super) fn split_on_square(path: &[[f64; 2]]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let Some(first) = path.first() else {
        return out;
    };
    let mut p = [wrap_angle(first[0]), wrap_angle(first[1])];
    let mut current = vec![(p[0], p[1])];
    for w in path.windows(2) {
        let mut rem = [wrap_angle(w[1][0] - w[0][0]), wrap_angle(w[1][1] - w[0][1])];
        // At most two edge crossings per step (|rem| ≤ π in each component); the bound only
        // guards against rounding.
        for _ in 0..6 {
            let mut s_min = f64::INFINITY;
            let mut axis = None;
            for k in 0..2 {
                let end = p[k] + rem[k];
                let s = if rem[k] > 0.0 && end > PI {
                    (PI - p[k]) / rem[k]
                } else if rem[k] < 0.0 && end < -PI {
                    (-PI - p[k]) / rem[k]
                } else {
                    continue;
                };
                if s < s_min {
                    s_min = s;
                    axis = Some(k);
                }
            }
            match axis {
                None => {
                    p = [p[0] + rem[0], p[1] + rem[1]];
                    current.push((p[0], p[1]));
                    break;
                }
                Some(k) => {
                    let s = s_min.clamp(0.0, 1.0);
                    let mut q = [p[0] + s * rem[0], p[1] + s * rem[1]];
                    let edge = if rem[k] > 0.0 { PI } else { -PI };
                    q[k] = edge;
                    current.push((q[0], q[1]));
                    out.push(std::mem::take(&mut current));
                    q[k] = -edge;
                    p = q;
                    current.push((p[0], p[1]));
                    rem = [rem[0] * (1.0 - s), rem[1] * (1.0 - s)];
                }
            }
        }
    }
    out.push(current);
    out.retain(|line| line.len() >= 2);
    out
}

/// The positions at which to draw a point of the torus on the square: the wrapped point, and
/// its copies on the opposite edges when it lies on an edge (±π are the same angle).
fn edge_copies(p: [f64; 2]) -> Vec<(f64, f64)> {
    let (a, b) = (wrap_angle(p[0]), wrap_angle(p[1]));
    let near = |v: f64| (v + PI).abs() < 1e-9;
    let xs: Vec<f64> = if near(a) { vec![a, PI] } else { vec![a] };
    let ys: Vec<f64> = if near(b) { vec![b, PI] } else { vec![b] };
    xs.iter()
        .flat_map(|&x| ys.iter().map(move |&y| (x, y)))
        .collect()
}

/// Legend entries for the trajectory, its ends and the equilibria.
fn path_entries(equilibria: &[EquilibriumMark]) -> Vec<Entry> {
    let mut entries = vec![
        Entry::new(
            Key::Line {
                color: PATH_COLOR,
                width: 3,
            },
            "trajectory",
        ),
        Entry::new(
            Key::Point {
                marker: Marker::Ring,
                color: PATH_COLOR,
            },
            "start",
        ),
        Entry::new(
            Key::Point {
                marker: Marker::Disc,
                color: PATH_COLOR,
            },
            "end",
        ),
    ];
    for (label, marker, color) in equilibrium_classes(equilibria) {
        entries.push(Entry::new(Key::Point { marker, color }, label));
    }
    entries
}

// ---------------------------------------------------------------------------------------------
// Flat torus

struct FlatTorus<'a> {
    title: &'a str,
    path: &'a [[f64; 2]],
    equilibria: &'a [EquilibriumMark],
}

impl Plot for FlatTorus<'_> {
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
        let mut chart = square_chart(&plot_area, pi_axis(), pi_axis(), 64, 76)?;
        chart
            .configure_mesh()
            .x_desc("θ₁ [rad]")
            .y_desc("θ₂ [rad]")
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .label_style(font(TICK_SIZE))
            .x_label_formatter(&|v| pi_label(*v))
            .y_label_formatter(&|v| pi_label(*v))
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .y_labels(5)
            .draw()?;
        draw_singular_lines(&mut chart, SINGULAR_COLOR)?;

        for line in split_on_square(self.path) {
            chart.draw_series(LineSeries::new(line, PATH_COLOR.stroke_width(3)))?;
        }
        let area = chart.plotting_area();
        if let (Some(first), Some(last)) = (self.path.first(), self.path.last()) {
            for at in edge_copies(*first) {
                draw_marker(area, at, Marker::Ring, 6, PATH_COLOR)?;
            }
            for at in edge_copies(*last) {
                draw_marker(area, at, Marker::Disc, 6, PATH_COLOR)?;
            }
        }
        let classes = equilibrium_classes(self.equilibria);
        for e in self.equilibria {
            let (p, label) = (&e.at, e.label());
            let Some((_, marker, color)) = classes.iter().find(|(l, _, _)| *l == label) else {
                continue;
            };
            for (copy, at) in edge_copies(*p).into_iter().enumerate() {
                draw_marker(area, at, *marker, 6, *color)?;
                if copy > 0 {
                    // Copies on the opposite edges are the same point: label it once.
                    continue;
                }
                // Label beside the point, on the side facing the square's centre.
                let (dx, h) = if at.0 > PI / 2.0 {
                    (-10, HPos::Right)
                } else {
                    (10, HPos::Left)
                };
                let (dy, v) = if at.1 > PI / 2.0 {
                    (10, VPos::Top)
                } else {
                    (-10, VPos::Bottom)
                };
                area.draw(
                    &(EmptyElement::at(at)
                        + Text::new(label.clone(), (dx, dy), font(NOTE_SIZE).pos(Pos::new(h, v)))),
                )?;
            }
        }

        let mut entries = path_entries(self.equilibria);
        entries.insert(
            3,
            Entry::new(
                Key::Dashed {
                    color: SINGULAR_COLOR,
                    width: 2,
                },
                "singular: θ₁ − θ₂ ∈ {0, π}",
            ),
        );
        draw_legend(&legend_area, 12, None, &entries)
    }
}

/// Draws a joint-space trajectory on the flat torus `[-π, π)²` and writes `out.svg` and
/// `out.png`.
///
/// `angle_path` holds `(θ₁, θ₂)` in radians, in any branch (angles are wrapped into
/// `[-π, π)`). Consecutive samples are joined along the shortest way on the torus, so the
/// path must be sampled finely enough that no step exceeds π in either angle; where the path
/// leaves the square through an edge the line is broken and resumes on the opposite edge.
/// The start is marked with a ring and the end with a disc.
///
/// The singular set of the two-link arm, θ₁ = θ₂ and θ₁ = θ₂ + π (mod 2π), is drawn dashed.
/// Each equilibrium is marked and labelled ([`EquilibriumMark::label`]); the marker follows its
/// kind: minima (disc, green), saddles (triangle, orange), maxima (square, red), spurious
/// equilibria of any kind (cross, purple), degenerate ones (diamond). Points on an edge of the square
/// are drawn on both edges.
///
/// # Errors
///
/// [`FigureError::Empty`] for an empty `angle_path`; [`FigureError::NonFinite`] for NaN or
/// infinite angles; [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
pub fn flat_torus(
    out: &Path,
    title: &str,
    angle_path: &[[f64; 2]],
    equilibria: &[EquilibriumMark],
) -> Result<(), FigureError> {
    check_nonempty("angle_path", angle_path)?;
    check_points("angle_path", angle_path)?;
    check_equilibria(equilibria)?;
    super::render(
        out,
        &FlatTorus {
            title,
            path: angle_path,
            equilibria,
        },
    )
}

// ---------------------------------------------------------------------------------------------
// Donut

struct Donut<'a> {
    title: &'a str,
    path: &'a [[f64; 2]],
    equilibria: &'a [EquilibriumMark],
    major: f64,
    minor: f64,
}

/// Something to draw in the painter's algorithm, keyed by depth.
enum Prim {
    /// A surface patch with its four corners (chart coordinates) and fill colour.
    Quad([(f64, f64, f64); 4], RGBColor),
    /// A trajectory segment.
    Segment((f64, f64, f64), (f64, f64, f64)),
    /// A segment of a reference circle (θ₁ = 0 or θ₂ = 0).
    Reference((f64, f64, f64), (f64, f64, f64)),
    /// An equilibrium (index into the list).
    Equilibrium(usize),
    /// Start or end of the trajectory.
    End(bool),
}

impl Donut<'_> {
    /// The embedding of the torus, in plotters' 3-D chart coordinates (its y axis points up):
    /// torus `(X, Y, Z) = ((R + ρ cos θ₂) cos θ₁, (R + ρ cos θ₂) sin θ₁, ρ sin θ₂)` maps to chart
    /// `(X, Z, −Y)`, which keeps the orientation (θ₁ turns counter-clockwise seen from above).
    fn embed(&self, t1: f64, t2: f64, lift: f64) -> (f64, f64, f64) {
        let rho = self.minor * lift;
        let w = self.major + rho * t2.cos();
        (w * t1.cos(), rho * t2.sin(), -w * t1.sin())
    }
}

/// Grid of the surface mesh: quads along θ₁ and along θ₂.
const N1: usize = 48;
const N2: usize = 24;

impl Plot for Donut<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 720)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let (plot_area, legend_area) = body.split_horizontally(720);
        let (plot_area, note_area) = plot_area.split_vertically(plot_area.dim_in_pixel().1 - 30);
        let a = self.major + self.minor;
        let (pw, ph) = plot_area.dim_in_pixel();
        let mut chart =
            ChartBuilder::on(&plot_area)
                .margin(10)
                .build_cartesian_3d(-a..a, -a..a, -a..a)?;
        // The projected donut is about s wide and 0.8 s tall.
        let s = (0.9 * f64::from(pw)).min(0.9 * f64::from(ph) / 0.8) as i32;
        chart.set_3d_pixel_range((s, s, s));
        chart.with_projection(|mut p| {
            p.pitch = 0.62;
            p.yaw = 0.35;
            p.scale = 1.0;
            p.into_matrix()
        });

        let coord = chart.as_coord_spec().clone();
        let depth = |p: &(f64, f64, f64)| f64::from(coord.projected_depth(&p.0, &p.1, &p.2));

        // Lambert shading with a light from the upper front left.
        let light = {
            let l = (-0.45_f64, 0.8_f64, 0.55_f64);
            let n = (l.0 * l.0 + l.1 * l.1 + l.2 * l.2).sqrt();
            (l.0 / n, l.1 / n, l.2 / n)
        };
        let base = RGBColor(222, 228, 238);
        let shadow = RGBColor(150, 158, 175);

        let mut prims: Vec<(f64, u8, Prim)> = Vec::with_capacity(N1 * N2 + self.path.len());
        let step1 = TAU / N1 as f64;
        let step2 = TAU / N2 as f64;
        // Quad depths indexed by (i, j) so that trajectory items are drawn right after the
        // patch they lie on.
        let mut quad_depth = vec![0.0; N1 * N2];
        for i in 0..N1 {
            for j in 0..N2 {
                let (u0, u1) = (-PI + i as f64 * step1, -PI + (i + 1) as f64 * step1);
                let (v0, v1) = (-PI + j as f64 * step2, -PI + (j + 1) as f64 * step2);
                let corners = [
                    self.embed(u0, v0, 1.0),
                    self.embed(u1, v0, 1.0),
                    self.embed(u1, v1, 1.0),
                    self.embed(u0, v1, 1.0),
                ];
                let d = corners.iter().map(depth).sum::<f64>() / 4.0;
                quad_depth[i * N2 + j] = d;
                // Outward normal at the patch centre, in chart coordinates.
                let (um, vm) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
                let normal = (vm.cos() * um.cos(), vm.sin(), -vm.cos() * um.sin());
                let lambert =
                    (normal.0 * light.0 + normal.1 * light.1 + normal.2 * light.2).max(0.0);
                let color = mix(shadow, base, 0.35 + 0.65 * lambert);
                prims.push((d, 0, Prim::Quad(corners, color)));
            }
        }
        let quad_of = |t1: f64, t2: f64| -> f64 {
            let i = (((wrap_angle(t1) + PI) / step1).floor() as usize).min(N1 - 1);
            let j = (((wrap_angle(t2) + PI) / step2).floor() as usize).min(N2 - 1);
            quad_depth[i * N2 + j]
        };

        // The trajectory, decimated evenly to at most DONUT_MAX_POINTS points.
        let n = self.path.len();
        let stride = n.div_ceil(DONUT_MAX_POINTS).max(1);
        let mut pts: Vec<[f64; 2]> = self.path.iter().step_by(stride).copied().collect();
        if let Some(&last) = self.path.last()
            && !(n - 1).is_multiple_of(stride)
        {
            pts.push(last);
        }
        let lift = 1.015;
        for w in pts.windows(2) {
            let (a0, b0) = (w[0][0], w[0][1]);
            // Follow the shortest way on the torus.
            let (a1, b1) = (a0 + wrap_angle(w[1][0] - a0), b0 + wrap_angle(w[1][1] - b0));
            let (am, bm) = (0.5 * (a0 + a1), 0.5 * (b0 + b1));
            prims.push((
                quad_of(am, bm),
                1,
                Prim::Segment(self.embed(a0, b0, lift), self.embed(a1, b1, lift)),
            ));
        }
        // Reference circles: the outer equator θ₂ = 0 and the meridian θ₁ = 0.
        let m = 4 * N1;
        for k in 0..m {
            let (u0, u1) = (TAU * k as f64 / m as f64, TAU * (k + 1) as f64 / m as f64);
            let um = 0.5 * (u0 + u1);
            prims.push((
                quad_of(um, 0.0),
                1,
                Prim::Reference(self.embed(u0, 0.0, 1.004), self.embed(u1, 0.0, 1.004)),
            ));
            prims.push((
                quad_of(0.0, um),
                1,
                Prim::Reference(self.embed(0.0, u0, 1.004), self.embed(0.0, u1, 1.004)),
            ));
        }
        if let (Some(first), Some(last)) = (self.path.first(), self.path.last()) {
            prims.push((quad_of(first[0], first[1]), 2, Prim::End(false)));
            prims.push((quad_of(last[0], last[1]), 2, Prim::End(true)));
        }
        for (k, e) in self.equilibria.iter().enumerate() {
            prims.push((quad_of(e.at[0], e.at[1]), 3, Prim::Equilibrium(k)));
        }
        // Far first (larger depth is farther from the viewer); within a patch, the patch first.
        prims.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));

        let classes = equilibrium_classes(self.equilibria);
        let area = chart.plotting_area();
        for (_, _, prim) in &prims {
            match prim {
                Prim::Quad(corners, color) => {
                    area.draw(&Polygon::new(corners.to_vec(), color.mix(0.6).filled()))?;
                    let mut edge = corners.to_vec();
                    edge.push(corners[0]);
                    area.draw(&PathElement::new(
                        edge,
                        RGBColor(110, 118, 135).mix(0.3).stroke_width(1),
                    ))?;
                }
                Prim::Segment(p, q) => {
                    area.draw(&PathElement::new(vec![*p, *q], PATH_COLOR.stroke_width(3)))?;
                }
                Prim::Reference(p, q) => {
                    area.draw(&PathElement::new(
                        vec![*p, *q],
                        REFERENCE_COLOR.stroke_width(1),
                    ))?;
                }
                Prim::End(is_end) => {
                    let p = if *is_end {
                        self.path.last()
                    } else {
                        self.path.first()
                    };
                    if let Some(p) = p {
                        let at = self.embed(p[0], p[1], lift);
                        let marker = if *is_end { Marker::Disc } else { Marker::Ring };
                        draw_marker(area, at, marker, 6, PATH_COLOR)?;
                    }
                }
                Prim::Equilibrium(k) => {
                    let Some(e) = self.equilibria.get(*k) else {
                        continue;
                    };
                    let (p, label) = (&e.at, e.label());
                    let Some((_, marker, color)) = classes.iter().find(|(l, _, _)| *l == label)
                    else {
                        continue;
                    };
                    let at = self.embed(p[0], p[1], lift);
                    draw_marker(area, at, *marker, 6, *color)?;
                }
            }
        }
        // Labels last, so that they stay readable; points on the far side of the surface
        // (outward normal pointing away from the viewer) say so.
        for e in self.equilibria {
            let (p, label) = (&e.at, e.label());
            let at = self.embed(p[0], p[1], lift);
            let out = self.embed(p[0], p[1], lift + 0.2);
            let behind = depth(&out) > depth(&at);
            let (text, color) = if behind {
                (format!("{label} (far side)"), RGBColor(110, 110, 110))
            } else {
                (label, BLACK)
            };
            area.draw(
                &(EmptyElement::at(at)
                    + Text::new(
                        text,
                        (9, -9),
                        font(NOTE_SIZE)
                            .color(&color)
                            .pos(Pos::new(HPos::Left, VPos::Bottom)),
                    )),
            )?;
        }

        let (nw, _) = note_area.dim_in_pixel();
        note_area.draw(&Text::new(
            format!(
                "((R + r cos θ₂) cos θ₁, (R + r cos θ₂) sin θ₁, r sin θ₂),  R = {}, r = {}",
                trim(self.major),
                trim(self.minor)
            ),
            (nw as i32 / 2, 12),
            font(NOTE_SIZE).pos(Pos::new(HPos::Center, VPos::Center)),
        ))?;

        let mut entries = path_entries(self.equilibria);
        entries.push(Entry::new(Key::Swatch(base), "torus"));
        entries.push(Entry::new(
            Key::Line {
                color: REFERENCE_COLOR,
                width: 1,
            },
            "circles θ₁ = 0, θ₂ = 0",
        ));
        draw_legend(&legend_area, 12, None, &entries)
    }
}

/// A number with at most three decimals and no trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Draws a joint-space trajectory on the torus embedded in 3-D (a donut) and writes
/// `out.svg` and `out.png`.
///
/// The angles `(θ₁, θ₂)` of `angle_path` are placed at
/// `((R + r cos θ₂) cos θ₁, (R + r cos θ₂) sin θ₁, r sin θ₂)` with `R = major`, `r = minor`.
/// The torus is drawn as a lightly shaded, translucent mesh; the trajectory as a thick line
/// (start: ring, end: disc) and the equilibria as labelled markers (styled as in
/// [`flat_torus`]). Surfaces and curves are drawn back to front, so the parts of the trajectory
/// behind the torus show faintly through it. Paths longer than 1500 points are decimated
/// evenly; consecutive points are joined along the shortest way on the torus.
///
/// # Errors
///
/// [`FigureError::Empty`] for an empty `angle_path`; [`FigureError::NonFinite`] for NaN or
/// infinite angles; [`FigureError::InvalidParameter`] unless `0 < minor < major` (finite);
/// [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
pub fn torus_donut(
    out: &Path,
    title: &str,
    angle_path: &[[f64; 2]],
    equilibria: &[EquilibriumMark],
    major: f64,
    minor: f64,
) -> Result<(), FigureError> {
    check_nonempty("angle_path", angle_path)?;
    check_points("angle_path", angle_path)?;
    check_equilibria(equilibria)?;
    check_positive("major", major)?;
    check_positive("minor", minor)?;
    if minor >= major {
        return Err(FigureError::InvalidParameter {
            what: "minor",
            reason: format!(
                "must be smaller than major ({major}) for an embedded torus, got {minor}"
            ),
        });
    }
    super::render(
        out,
        &Donut {
            title,
            path: angle_path,
            equilibria,
            major,
            minor,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping() {
        assert!((wrap_angle(3.0 * PI) + PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-PI) + PI).abs() < 1e-12);
    }

    #[test]
    fn path_is_split_at_the_edge() {
        // θ₁ runs once around, θ₂ fixed: two pieces, each inside the square.
        let path: Vec<[f64; 2]> = (0..=100)
            .map(|k| [-0.5 + TAU * f64::from(k) / 100.0, 0.3])
            .collect();
        let lines = split_on_square(&path);
        assert_eq!(lines.len(), 2);
        for line in &lines {
            for w in line.windows(2) {
                assert!((w[1].0 - w[0].0).abs() < 0.1);
            }
            for p in line {
                assert!(p.0.abs() <= PI + 1e-12 && p.1.abs() <= PI + 1e-12);
            }
        }
    }
}
