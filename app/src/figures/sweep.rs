//! Figures of a sweep: the success rate against a parameter, and a histogram.

use super::{
    AXIS_DESC_SIZE, FigureError, GRID_BOLD, GRID_LIGHT, Plot, TICK_SIZE, check_nonempty,
    check_values, font, palette, tick_label, tick_step, titled,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

struct Rate<'a> {
    title: &'a str,
    x_label: &'a str,
    points: &'a [(f64, f64)],
    log_x: bool,
}

impl Plot for Rate<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 560)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let map = |x: f64| if self.log_x { x.log10() } else { x };
        let (lo, hi) = self
            .points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(map(p.0)), b.max(map(p.0)))
            });
        let (x0, x1) = super::axis_range("points", lo, hi)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, -0.02..1.02)?;
        let log_x = self.log_x;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc("success rate (converged)")
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .label_style(font(TICK_SIZE))
            .x_label_formatter(&|v| {
                if log_x {
                    significant(10f64.powf(*v))
                } else {
                    tick_label(*v, tick_step(x0, x1, 10))
                }
            })
            .y_label_formatter(&|v| format!("{v:.1}"))
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .x_labels(10)
            .y_labels(11)
            .draw()?;
        let color = palette(0);
        chart.draw_series(LineSeries::new(
            self.points.iter().map(|&(x, r)| (map(x), r)),
            color.stroke_width(2),
        ))?;
        chart.draw_series(
            self.points
                .iter()
                .map(|&(x, r)| Circle::new((map(x), r), 5, color.filled())),
        )?;
        Ok(())
    }
}

/// `x` with three significant digits: `1.58`, `25.1`, `631`, `1.58e-5`.
fn significant(x: f64) -> String {
    let a = x.abs();
    if !(1e-3..1e4).contains(&a) {
        format!("{x:.2e}")
    } else if a >= 100.0 {
        format!("{x:.0}")
    } else if a >= 10.0 {
        format!("{x:.1}")
    } else if a >= 1.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.3}")
    }
}

/// Draws a success rate (in `[0, 1]`) against a parameter as points joined by a line, and
/// writes `out.svg` and `out.png`. `points` are `(x, rate)` in increasing `x`; with `log_x`
/// the horizontal axis is logarithmic (all `x` must be positive).
///
/// # Errors
/// [`FigureError::Empty`] for no points, [`FigureError::NonFinite`] for a non-finite `x` or
/// rate, [`FigureError::InvalidParameter`] for a rate outside `[0, 1]` or a non-positive `x`
/// on a log axis; [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
///
/// # Example
/// ```
/// let dir = std::env::temp_dir().join("covariant-doc-success-rate");
/// covariant_app::figures::success_rate(&dir.join("rate"), "k1", "k1", &[(100.0, 0.5), (200.0, 1.0)], false).unwrap();
/// assert!(dir.join("rate.svg").exists());
/// ```
pub fn success_rate(
    out: &Path,
    title: &str,
    x_label: &str,
    points: &[(f64, f64)],
    log_x: bool,
) -> Result<(), FigureError> {
    check_nonempty("points", points)?;
    let xs: Vec<f64> = points.iter().map(|p| p.0).collect();
    let rates: Vec<f64> = points.iter().map(|p| p.1).collect();
    check_values("points", &xs)?;
    check_values("rates", &rates)?;
    if rates.iter().any(|r| !(0.0..=1.0).contains(r)) {
        return Err(FigureError::InvalidParameter {
            what: "rates",
            reason: "a rate must be in [0, 1]".into(),
        });
    }
    if log_x && xs.iter().any(|&x| x <= 0.0) {
        return Err(FigureError::InvalidParameter {
            what: "points",
            reason: "a log axis needs positive x".into(),
        });
    }
    super::render(
        out,
        &Rate {
            title,
            x_label,
            points,
            log_x,
        },
    )
}

struct Histogram<'a> {
    title: &'a str,
    x_label: &'a str,
    edges: Vec<f64>,
    counts: Vec<usize>,
}

impl Plot for Histogram<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 560)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let (x0, x1) = (self.edges[0], self.edges[self.edges.len() - 1]);
        let top = self.counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.08;
        let mut chart = ChartBuilder::on(&body)
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, 0.0..top)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc("runs")
            .axis_desc_style(font(AXIS_DESC_SIZE))
            .label_style(font(TICK_SIZE))
            .x_label_formatter(&|v| tick_label(*v, tick_step(x0, x1, 10)))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .bold_line_style(GRID_BOLD)
            .light_line_style(GRID_LIGHT)
            .x_labels(10)
            .draw()?;
        let color = palette(0);
        chart.draw_series(self.counts.iter().enumerate().map(|(i, &c)| {
            Rectangle::new(
                [(self.edges[i], 0.0), (self.edges[i + 1], c as f64)],
                color.mix(0.8).filled(),
            )
        }))?;
        Ok(())
    }
}

/// Draws the histogram of `values` in `bins` equal bins between their least and greatest
/// value, and writes `out.svg` and `out.png`.
///
/// # Errors
/// [`FigureError::Empty`] for no values or no bins, [`FigureError::NonFinite`] for a
/// non-finite value; [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
///
/// # Example
/// ```
/// let dir = std::env::temp_dir().join("covariant-doc-histogram");
/// covariant_app::figures::histogram(&dir.join("h"), "settling", "t [s]", &[1.0, 1.5, 1.2], 10).unwrap();
/// assert!(dir.join("h.png").exists());
/// ```
pub fn histogram(
    out: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> Result<(), FigureError> {
    check_nonempty("values", values)?;
    check_values("values", values)?;
    if bins == 0 {
        return Err(FigureError::Empty { what: "bins" });
    }
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    };
    let width = (hi - lo) / bins as f64;
    if !(width.is_finite() && width > 0.0) {
        return Err(FigureError::InvalidParameter {
            what: "values",
            reason: format!("their range [{lo:e}, {hi:e}] is too wide or too narrow to bin"),
        });
    }
    let edges: Vec<f64> = (0..=bins).map(|i| lo + width * i as f64).collect();
    let mut counts = vec![0; bins];
    for &v in values {
        let i = (((v - lo) / width) as usize).min(bins - 1);
        counts[i] += 1;
    }
    super::render(
        out,
        &Histogram {
            title,
            x_label,
            edges,
            counts,
        },
    )
}
