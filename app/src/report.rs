//! Figures of a run: the arm in the workspace, the trajectory on the torus, time series, and the
//! animation, drawn from a [`RunReport`](crate::scenario::RunReport) with [`crate::figures`].

use crate::figures::{
    EquilibriumMark, FigureError, RGBColor, arm_animation, arm_snapshots, basin_map, flat_torus,
    histogram, success_rate, time_series, time_series_shaded, torus_donut,
};
use crate::scenario::{BasinMap, Outcome, RunOutcome, RunReport};
use crate::sweep::{Header, KeyPath, SweepRow, Values};
use std::path::{Path, PathBuf};

/// Snapshots drawn in the workspace figure.
const SNAPSHOTS: usize = 8;
/// Frames of the animation (at most).
const FRAMES: usize = 100;

/// Writes the figures of one run into `dir`, named after the run, and returns their paths
/// (without extension; SVG and PNG are written for each, and a GIF for the animation).
///
/// Planar runs get the arm at snapshots with the tool path and the target (and the constraint
/// curve), joint angles and tool error against time, `V` and `E` on a log scale, `|Ψ|` for
/// constrained runs, the normal contact force with the lift-off intervals shaded for a
/// one-sided contact, and the animation; two-link runs also get the trajectory on the torus, as
/// the embedded donut and as the flat square with the singular set and the equilibria. Runs
/// with an error have no figures.
///
/// # Errors
/// A figure that cannot be drawn or written.
pub fn write_figures(report: &RunReport, dir: &Path) -> Result<Vec<PathBuf>, FigureError> {
    let tr = &report.trajectory;
    if report.error.is_some() || tr.t.len() < 2 {
        return Ok(Vec::new());
    }
    let mut written = Vec::new();
    let name = &report.name;
    let path = |suffix: &str| dir.join(format!("{name}-{suffix}"));
    let dof = tr.q[0].len();
    let planar = report.x_d.len() == 2;
    let t = &tr.t;

    // joint angles and tool error against time
    let angles: Vec<Vec<f64>> = (0..dof)
        .map(|i| tr.q.iter().map(|q| q[i]).collect())
        .collect();
    let names: Vec<String> = (0..dof)
        .map(|i| {
            if planar {
                format!("θ{} [rad]", i + 1)
            } else {
                format!("q{} [rad]", i + 1)
            }
        })
        .collect();
    let series: Vec<(&str, &[f64])> = names
        .iter()
        .zip(&angles)
        .map(|(n, a)| (n.as_str(), a.as_slice()))
        .collect();
    let title_angles = if planar {
        format!("{name}: absolute link angles")
    } else {
        format!("{name}: joint coordinates")
    };
    let p = path("angles");
    time_series(&p, &title_angles, t, &series, "angle [rad]", false)?;
    written.push(p);
    let error: Vec<f64> = tr
        .tool
        .iter()
        .map(|x| {
            x.iter()
                .zip(&report.x_d)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    // a pointing task without a position target has no tool error
    if !report.x_d.is_empty() {
        let p = path("tool-error");
        time_series(
            &p,
            &format!("{name}: tool error |x − x_d|"),
            t,
            &[("|x − x_d| [m]", &error)],
            "error [m]",
            true,
        )?;
        written.push(p);
    }
    if tr.orientation_error.len() == t.len() {
        let p = path("orientation-error");
        time_series(
            &p,
            &format!("{name}: orientation error of the tool frame"),
            t,
            &[("geodesic angle [rad]", &tr.orientation_error)],
            "error [rad]",
            true,
        )?;
        written.push(p);
    }
    let p = path("energy");
    time_series(
        &p,
        &format!("{name}: potential V and closed-loop energy E"),
        t,
        &[("V [J]", &tr.potential), ("E = ½|v|² + V [J]", &tr.energy)],
        "energy [J]",
        true,
    )?;
    written.push(p);
    if tr.psi.iter().any(|&p| p != 0.0) || !tr.surface_curve.is_empty() {
        let abs_psi: Vec<f64> = tr.psi.iter().map(|p| p.abs()).collect();
        let p = path("constraint");
        time_series(
            &p,
            &format!("{name}: constraint drift |Ψ(q(t))|"),
            t,
            &[("|Ψ|", &abs_psi)],
            "|Ψ| [-]",
            true,
        )?;
        written.push(p);
    }
    if let Some(contact) = report
        .contact
        .as_ref()
        .filter(|c| c.normal_force.len() == t.len())
    {
        let p = path("contact-force");
        time_series_shaded(
            &p,
            &format!("{name}: normal contact force (one-sided surface)"),
            t,
            &[("normal force [N]", &contact.normal_force)],
            "force [N]",
            false,
            &contact.liftoff_intervals,
            "lifted off (free flight)",
        )?;
        written.push(p);
    }
    if !planar {
        return Ok(written);
    }

    // the arm in the workspace
    let polylines: Vec<Vec<[f64; 2]>> = tr
        .joints
        .iter()
        .map(|poly| poly.iter().map(|p| [p[0], p[1]]).collect())
        .collect();
    let tool_path: Vec<[f64; 2]> = tr.tool.iter().map(|x| [x[0], x[1]]).collect();
    let reach = polylines
        .iter()
        .flatten()
        .chain(tr.surface_curve.iter())
        .map(|p| p[0].abs().max(p[1].abs()))
        .fold(0.0, f64::max);
    let extent = (reach * 1.15).max(0.1);
    let target = [report.x_d[0], report.x_d[1]];
    let surface = (!tr.surface_curve.is_empty()).then_some(tr.surface_curve.as_slice());
    let picks: Vec<usize> = (0..SNAPSHOTS)
        .map(|k| k * (t.len() - 1) / (SNAPSHOTS - 1))
        .collect();
    let snaps: Vec<Vec<[f64; 2]>> = picks.iter().map(|&i| polylines[i].clone()).collect();
    let times: Vec<f64> = picks.iter().map(|&i| t[i]).collect();
    let p = path("arm");
    arm_snapshots(
        &p,
        &format!("{name}: the arm at {SNAPSHOTS} instants"),
        &snaps,
        &times,
        &tool_path,
        target,
        surface,
        extent,
    )?;
    written.push(p);
    let frames = FRAMES.min(t.len());
    let picks: Vec<usize> = (0..frames)
        .map(|k| k * (t.len() - 1) / (frames - 1).max(1))
        .collect();
    let snaps: Vec<Vec<[f64; 2]>> = picks.iter().map(|&i| polylines[i].clone()).collect();
    let path_frames: Vec<[f64; 2]> = picks.iter().map(|&i| tool_path[i]).collect();
    let p = path("animation");
    arm_animation(&p, &snaps, &path_frames, target, surface, extent, 80)?;
    written.push(p);

    // the torus, for two-link arms
    if dof == 2 {
        let angle_path: Vec<[f64; 2]> = tr.q.iter().map(|q| [q[0], q[1]]).collect();
        let eq: Vec<EquilibriumMark> = report
            .equilibria
            .iter()
            .map(|e| EquilibriumMark {
                at: [e.q[0], e.q[1]],
                kind: e.kind,
                spurious: e.spurious,
            })
            .collect();
        let p = path("torus-flat");
        flat_torus(
            &p,
            &format!("{name}: trajectory on the torus (θ₁, θ₂)"),
            &angle_path,
            &eq,
        )?;
        written.push(p);
        let p = path("torus-donut");
        torus_donut(
            &p,
            &format!("{name}: trajectory on the embedded torus"),
            &angle_path,
            &eq,
            2.0,
            0.8,
        )?;
        written.push(p);
    }
    Ok(written)
}

/// Writes the basin-of-attraction map of a scenario as `dir/basins` (SVG and PNG).
///
/// # Errors
/// A figure that cannot be drawn or written.
pub fn write_basin_figure(map: &BasinMap, name: &str, dir: &Path) -> Result<PathBuf, FigureError> {
    let labels: Vec<Vec<u8>> = map
        .outcomes
        .iter()
        .map(|row| {
            row.iter()
                .map(|o| Outcome::ALL.iter().position(|x| x == o).unwrap_or(3) as u8)
                .collect()
        })
        .collect();
    let classes = [
        ("x_d, elbow up", RGBColor(46, 125, 200)),
        ("x_d, elbow down", RGBColor(235, 140, 40)),
        ("spurious", RGBColor(150, 40, 160)),
        ("still moving", RGBColor(160, 160, 160)),
    ];
    let p = dir.join("basins");
    basin_map(
        &p,
        &format!("{name}: where rest starts on the torus end"),
        &labels,
        &classes,
        true,
    )?;
    Ok(p)
}

/// Bins for the success rate against a distribution's values.
const RATE_BINS: usize = 20;

/// Bins of the settling-time histogram.
const SETTLING_BINS: usize = 30;

/// `(x, success rate)` of parameter `j`: per distinct value for a list, per bin of
/// [`RATE_BINS`] equal bins (equal in `ln x` for a log-uniform law) over the drawn range for a
/// distribution, at the bin's centre; empty bins are left out. A failed run counts as a
/// failure.
fn rate_points(values: &Values, rows: &[SweepRow], j: usize) -> Vec<(f64, f64)> {
    let ok = |r: &SweepRow| r.outcome == RunOutcome::Converged;
    if let Values::List { values, .. } = values {
        let mut distinct = values.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        return distinct
            .into_iter()
            .filter_map(|x| {
                let at: Vec<&SweepRow> = rows.iter().filter(|r| r.values[j] == x).collect();
                let n = at.len();
                (n > 0).then(|| (x, at.iter().filter(|r| ok(r)).count() as f64 / n as f64))
            })
            .collect();
    }
    let log = matches!(values, Values::LogUniform { .. });
    let f = |x: f64| if log { x.ln() } else { x };
    let (lo, hi) = rows
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(f(r.values[j])), b.max(f(r.values[j])))
        });
    let width = if hi > lo {
        (hi - lo) / RATE_BINS as f64
    } else {
        1.0
    };
    let mut n = [0usize; RATE_BINS];
    let mut good = [0usize; RATE_BINS];
    for r in rows {
        let b = (((f(r.values[j]) - lo) / width) as usize).min(RATE_BINS - 1);
        n[b] += 1;
        good[b] += usize::from(ok(r));
    }
    (0..RATE_BINS)
        .filter(|&b| n[b] > 0)
        .map(|b| {
            let c = lo + width * (b as f64 + 0.5);
            (if log { c.exp() } else { c }, good[b] as f64 / n[b] as f64)
        })
        .collect()
}

/// Writes the figures of a sweep into `dir`: `success-<path>` (SVG and PNG) for each
/// parameter (the success rate against it: per distinct value of a list, per bin of 20 equal
/// bins, in `ln x` for a log-uniform law, of a distribution), and `settling-times`, the
/// histogram of the converged runs' settling times (left out when no run converged).
///
/// # Errors
/// A figure that cannot be drawn or written.
pub fn write_sweep_figures(
    header: &Header,
    rows: &[SweepRow],
    dir: &Path,
) -> Result<Vec<PathBuf>, FigureError> {
    let mut written = Vec::new();
    if rows.is_empty() {
        return Ok(written);
    }
    for (j, p) in header.parameters.iter().enumerate() {
        let stem = KeyPath::parse(&p.path)
            .map(|k| k.file_stem())
            .map_err(|e| FigureError::InvalidParameter {
                what: "parameter",
                reason: e.to_string(),
            })?;
        let out = dir.join(format!("success-{stem}"));
        let points = rate_points(&p.values, rows, j);
        success_rate(
            &out,
            &format!("{}: success rate against {}", header.name, p.path),
            &p.path,
            &points,
            matches!(p.values, Values::LogUniform { .. }),
        )?;
        written.push(with_svg(&out));
    }
    let settling: Vec<f64> = rows
        .iter()
        .filter(|r| r.outcome == RunOutcome::Converged)
        .filter_map(|r| r.settling_time)
        .collect();
    if !settling.is_empty() {
        let out = dir.join("settling-times");
        histogram(
            &out,
            &format!(
                "{}: settling times of {} converged runs",
                header.name,
                settling.len()
            ),
            "settling time [s]",
            &settling,
            SETTLING_BINS,
        )?;
        written.push(with_svg(&out));
    }
    Ok(written)
}

fn with_svg(stem: &Path) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".svg");
    PathBuf::from(s)
}
