//! Quantities against time.

use super::{
    AXIS_DESC_SIZE, Entry, FigureError, GRID_BOLD, GRID_LIGHT, Key, KeyedAxis, Plot, TICK_SIZE,
    check_at_least, check_nonempty, check_values, draw_legend, font, palette, tick_label,
    tick_step, titled,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The fill of shaded time intervals (a light grey-blue).
const SHADE: RGBColor = RGBColor(214, 226, 240);

/// Non-positive values on a log axis are drawn at this fraction of the largest value.
pub(super) const LOG_FLOOR: f64 = 1e-16;

struct TimeSeries<'a> {
    title: &'a str,
    t: &'a [f64],
    series: &'a [(&'a str, &'a [f64])],
    y_label: &'a str,
    log_y: bool,
    /// Time intervals shaded behind the lines, with their legend label.
    shaded: (&'a [(f64, f64)], &'a str),
}

/// Writes a number as a power of ten with superscript exponent: `10⁻⁶`.
fn power_of_ten(e: i32) -> String {
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if e < 0 {
        s.push('⁻');
    }
    for c in e.unsigned_abs().to_string().chars() {
        let d = c.to_digit(10).unwrap_or(0) as usize;
        s.push(SUP[d]);
    }
    s
}

impl Plot for TimeSeries<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 600)
    }

    fn draw<DB>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError>
    where
        DB: DrawingBackend,
        DB::ErrorType: 'static,
    {
        let body = titled(root, self.title)?;
        let (plot_area, legend_area) = body.split_horizontally(730);

        let (t0, t1) = self
            .t
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (t0, t1) = if t1 > t0 {
            (t0, t1)
        } else {
            super::axis_range("t", t0, t1)?
        };

        // On a log axis, plot log10 of the values clipped at the floor.
        let floor = if self.log_y {
            let max = self
                .series
                .iter()
                .flat_map(|(_, v)| v.iter().copied())
                .fold(0.0_f64, f64::max);
            let max = if max > 0.0 { max } else { 1.0 };
            (max * LOG_FLOOR).max(f64::MIN_POSITIVE)
        } else {
            0.0
        };
        let map = |v: f64| if self.log_y { v.max(floor).log10() } else { v };
        let clipped = self.log_y
            && self
                .series
                .iter()
                .any(|(_, v)| v.iter().any(|&x| x < floor));
        let (y0, y1) = self
            .series
            .iter()
            .flat_map(|(_, v)| v.iter().map(|&x| map(x)))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let (y0, y1) = if self.log_y {
            let (lo, hi) = (y0.floor(), y1.ceil());
            if hi > lo {
                (lo, hi)
            } else {
                (lo - 1.0, hi + 1.0)
            }
        } else {
            super::axis_range("series", y0, y1)?
        };

        let log_y = self.log_y;

        let mut builder = ChartBuilder::on(&plot_area);
        builder
            .margin(12)
            .x_label_area_size(56)
            .y_label_area_size(if log_y { 80 } else { 90 });
        if log_y {
            let decades = (y1 - y0).round() as i32;
            let step = (decades + 9) / 10;
            let step = step.max(1);
            let bold: Vec<f64> = (y0 as i32..=y1 as i32)
                .filter(|e| (e - y0 as i32) % step == 0)
                .map(f64::from)
                .collect();
            let light: Vec<f64> = if step == 1 {
                (y0 as i32..y1 as i32)
                    .flat_map(|e| (2..10).map(move |m| f64::from(e) + f64::from(m).log10()))
                    .collect()
            } else {
                (y0 as i32..=y1 as i32).map(f64::from).collect()
            };
            let y_range = KeyedAxis::new(y0..y1, bold, light);
            let mut chart = builder.build_cartesian_2d(t0..t1, y_range)?;
            chart.draw_series(self.shaded.0.iter().map(|&(a, b)| {
                Rectangle::new([(a.max(t0), y0), (b.min(t1), y1)], SHADE.filled())
            }))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(self.y_label)
                .axis_desc_style(font(AXIS_DESC_SIZE))
                .label_style(font(TICK_SIZE))
                .x_label_formatter(&|v| tick_label(*v, tick_step(t0, t1, 10)))
                .y_label_formatter(&|v| power_of_ten(v.round() as i32))
                .bold_line_style(GRID_BOLD)
                .light_line_style(GRID_LIGHT)
                .x_labels(10)
                .draw()?;
            for (i, (_, values)) in self.series.iter().enumerate() {
                chart.draw_series(LineSeries::new(
                    self.t.iter().zip(values.iter()).map(|(&t, &v)| (t, map(v))),
                    palette(i).stroke_width(2),
                ))?;
            }
        } else {
            let mut chart = builder.build_cartesian_2d(t0..t1, y0..y1)?;
            chart.draw_series(self.shaded.0.iter().map(|&(a, b)| {
                Rectangle::new([(a.max(t0), y0), (b.min(t1), y1)], SHADE.filled())
            }))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(self.y_label)
                .axis_desc_style(font(AXIS_DESC_SIZE))
                .label_style(font(TICK_SIZE))
                .x_label_formatter(&|v| tick_label(*v, tick_step(t0, t1, 10)))
                .y_label_formatter(&|v| tick_label(*v, tick_step(y0, y1, 10)))
                .bold_line_style(GRID_BOLD)
                .light_line_style(GRID_LIGHT)
                .x_labels(10)
                .y_labels(10)
                .draw()?;
            for (i, (_, values)) in self.series.iter().enumerate() {
                chart.draw_series(LineSeries::new(
                    self.t.iter().zip(values.iter()).map(|(&t, &v)| (t, v)),
                    palette(i).stroke_width(2),
                ))?;
            }
        }

        let mut entries: Vec<Entry> = self
            .series
            .iter()
            .enumerate()
            .map(|(i, (name, _))| {
                Entry::new(
                    Key::Line {
                        color: palette(i),
                        width: 2,
                    },
                    *name,
                )
            })
            .collect();
        if !self.shaded.0.is_empty() {
            entries.push(Entry::new(Key::Swatch(SHADE), self.shaded.1));
        }
        if clipped {
            entries.push(Entry::new(Key::Note, "values < 10⁻¹⁶ × max (incl. 0)"));
            entries.push(Entry::new(Key::Note, "are drawn at that floor"));
        }
        draw_legend(&legend_area, 12, None, &entries)
    }
}

/// Draws quantities against time and writes `out.svg` and `out.png`.
///
/// Each `(name, values)` in `series` is drawn as a line against `t` (seconds) and listed by
/// `name` in the legend; `y_label` labels the vertical axis (include the unit, e.g. `"V [J]"`).
///
/// With `log_y` the vertical axis is logarithmic (ticks at powers of ten). A log axis cannot
/// show zero or negative values, so every value below the floor `1e-16 × max` (where `max` is
/// the largest value over all series, or 1 when none is positive) — zeros and negative values
/// included — is drawn at the floor; the legend says so. This suits energies and Lyapunov
/// functions that decay to round-off.
///
/// # Errors
///
/// [`FigureError::Empty`] when `series` is empty; [`FigureError::TooFew`] when `t` has fewer
/// than two samples; [`FigureError::LengthMismatch`] when a series' length differs from `t`'s;
/// [`FigureError::NonFinite`] for NaN or infinite times or values;
/// [`FigureError::InvalidParameter`] when the range of times or values overflows `f64`;
/// [`FigureError::Io`] / [`FigureError::Drawing`] when writing fails.
pub fn time_series(
    out: &Path,
    title: &str,
    t: &[f64],
    series: &[(&str, &[f64])],
    y_label: &str,
    log_y: bool,
) -> Result<(), FigureError> {
    time_series_shaded(out, title, t, series, y_label, log_y, &[], "")
}

/// [`time_series`] with the time intervals `shaded` (`[t_start, t_end]`, clipped to the
/// range of `t`) filled behind the lines and listed in the legend as `shade_label`: e.g. the
/// contact force of a one-sided contact with its lift-off (free-flight) intervals shaded.
///
/// # Errors
/// As [`time_series`], and [`FigureError::NonFinite`] for an interval end that is not finite.
#[allow(clippy::too_many_arguments)]
pub fn time_series_shaded(
    out: &Path,
    title: &str,
    t: &[f64],
    series: &[(&str, &[f64])],
    y_label: &str,
    log_y: bool,
    shaded: &[(f64, f64)],
    shade_label: &str,
) -> Result<(), FigureError> {
    let ends: Vec<f64> = shaded.iter().flat_map(|&(a, b)| [a, b]).collect();
    check_values("shaded", &ends)?;
    check_at_least("t", t, 2)?;
    check_values("t", t)?;
    check_nonempty("series", series)?;
    for (_, values) in series {
        if values.len() != t.len() {
            return Err(FigureError::LengthMismatch {
                what: "series",
                expected: t.len(),
                found: values.len(),
            });
        }
        check_values("series", values)?;
    }
    let span = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        (hi - lo).is_finite()
    };
    if !span(&mut t.iter().copied()) {
        return Err(FigureError::InvalidParameter {
            what: "t",
            reason: "the range of times overflows".to_string(),
        });
    }
    if !span(&mut series.iter().flat_map(|(_, v)| v.iter().copied())) {
        return Err(FigureError::InvalidParameter {
            what: "series",
            reason: "the range of values overflows".to_string(),
        });
    }
    super::render(
        out,
        &TimeSeries {
            title,
            t,
            series,
            y_label,
            log_y,
            shaded: (shaded, shade_label),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn superscripts() {
        assert_eq!(power_of_ten(-16), "10⁻¹⁶");
        assert_eq!(power_of_ten(0), "10⁰");
        assert_eq!(power_of_ten(3), "10³");
    }
}
