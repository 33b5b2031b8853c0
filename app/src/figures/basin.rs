//! Basins of attraction over the joint torus as a coloured grid.

use super::{
    AXIS_DESC_SIZE, Entry, FigureError, Key, Plot, TICK_SIZE, check_nonempty, draw_legend,
    draw_singular_lines, font, pi_axis, pi_label, square_chart, titled,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::f64::consts::{PI, TAU};
use std::path::Path;

struct Basin<'a> {
    title: &'a str,
    labels: &'a [Vec<u8>],
    classes: &'a [(&'a str, RGBColor)],
    overlay_singular: bool,
}

impl Plot for Basin<'_> {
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

        let rows = self.labels.len();
        let cols = self.labels.first().map_or(0, Vec::len);
        let dy = TAU / rows as f64;
        let dx = TAU / cols as f64;
        // One rectangle per run of equal labels within a row keeps the SVG small.
        let mut counts = vec![0_usize; self.classes.len()];
        for (r, row) in self.labels.iter().enumerate() {
            let y0 = -PI + r as f64 * dy;
            let y1 = y0 + dy;
            let mut start = 0;
            while start < row.len() {
                let label = row[start];
                let mut end = start + 1;
                while end < row.len() && row[end] == label {
                    end += 1;
                }
                let class = usize::from(label);
                if let Some((_, color)) = self.classes.get(class) {
                    if let Some(c) = counts.get_mut(class) {
                        *c += end - start;
                    }
                    let x0 = -PI + start as f64 * dx;
                    let x1 = -PI + end as f64 * dx;
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x0, y0), (x1, y1)],
                        color.filled(),
                    )))?;
                }
                start = end;
            }
        }

        // Axes and ticks over the image, without grid lines.
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("θ₁ [rad]")
            .y_desc("θ₂ [rad]")
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .label_style(font(TICK_SIZE))
            .x_label_formatter(&|v| pi_label(*v))
            .y_label_formatter(&|v| pi_label(*v))
            .y_labels(5)
            .draw()?;
        if self.overlay_singular {
            draw_singular_lines(&mut chart, BLACK)?;
        }
        chart.plotting_area().draw(&Rectangle::new(
            [(-PI, -PI), (PI, PI)],
            BLACK.stroke_width(1),
        ))?;

        let total = (rows * cols).max(1) as f64;
        let mut entries: Vec<Entry> = self
            .classes
            .iter()
            .zip(&counts)
            .map(|((name, color), &count)| {
                Entry::new(
                    Key::Swatch(*color),
                    format!("{name} ({:.1} %)", 100.0 * count as f64 / total),
                )
            })
            .collect();
        if self.overlay_singular {
            entries.push(Entry::new(
                Key::Dashed {
                    color: BLACK,
                    width: 2,
                },
                "singular: θ₁ − θ₂ ∈ {0, π}",
            ));
        }
        entries.push(Entry::new(
            Key::Note,
            format!("grid {cols} × {rows} (θ₁ × θ₂)"),
        ));
        draw_legend(&legend_area, 12, Some("basin (share of grid)"), &entries)
    }
}

/// Draws a basin map over the joint torus and writes `out.svg` and `out.png`.
///
/// `labels[r][c]` is the class of the initial condition in cell `(r, c)` of a regular grid on
/// `[-π, π)²`: rows run over θ₂ (row 0 at θ₂ = −π, at the bottom) and columns over θ₁ (column
/// 0 at θ₁ = −π, on the left); cell `(r, c)` covers
/// `θ₁ ∈ [−π + c·2π/cols, −π + (c+1)·2π/cols)` and likewise in θ₂. Label `k` is drawn in the
/// colour `classes[k].1` and listed in the legend as `classes[k].0` with its share of the grid.
/// With `overlay_singular` the singular set θ₁ = θ₂, θ₁ = θ₂ + π (mod 2π) is drawn on top.
///
/// # Errors
///
/// [`FigureError::Empty`] when `labels`, its first row, or `classes` is empty;
/// [`FigureError::LengthMismatch`] when rows differ in length;
/// [`FigureError::UnknownClass`] for a label `>= classes.len()`;
/// [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
pub fn basin_map(
    out: &Path,
    title: &str,
    labels: &[Vec<u8>],
    classes: &[(&str, RGBColor)],
    overlay_singular: bool,
) -> Result<(), FigureError> {
    check_nonempty("labels", labels)?;
    check_nonempty("classes", classes)?;
    let cols = labels[0].len();
    check_nonempty("labels row", &labels[0])?;
    for (row, r) in labels.iter().enumerate() {
        if r.len() != cols {
            return Err(FigureError::LengthMismatch {
                what: "labels row",
                expected: cols,
                found: r.len(),
            });
        }
        if let Some(col) = r.iter().position(|&l| usize::from(l) >= classes.len()) {
            return Err(FigureError::UnknownClass {
                label: r[col],
                row,
                col,
                classes: classes.len(),
            });
        }
    }
    super::render(
        out,
        &Basin {
            title,
            labels,
            classes,
            overlay_singular,
        },
    )
}
