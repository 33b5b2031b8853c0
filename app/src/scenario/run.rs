//! Running a scenario: the closed loop integrated once, the equilibrium analysis, and the
//! [`RunReport`] with the sampled trajectory.

use super::build::{AnySurface, ScenarioPlant, Setup, WithSetup, is_planar, reported, with_setup};
use super::error::ScenarioError;
use super::format::{ControllerKind, Scenario, check_name};
use super::summary::{ComponentRow, EquilibriumRow, Finding, RunReport, Trajectory, parameters};
use covariant_control::{SimulationOf, Surface};
use covariant_geom::chart::wrap_angle;
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{Lagrangian, Model};
use nalgebra::{DefaultAllocator, OVector, SVector};

/// Runs a scenario. Invalid setups (a start off the surface, a vanishing constraint gradient at
/// the start, …) are reported in [`RunReport::error`], not as an `Err`.
///
/// # Errors
/// Only a scenario that cannot be built at all (bad field values or name, an unreadable URDF,
/// an unsupported number of joints).
///
/// # Example
/// ```
/// use covariant_app::scenario::{PAPER_SCENARIOS, Scenario, run};
/// let mut s = Scenario::from_toml(PAPER_SCENARIOS[0].1).unwrap();
/// s.analysis.equilibria = false;
/// s.simulation.horizon = 0.5;
/// let report = run(&s).unwrap();
/// assert!(report.error.is_none());
/// assert_eq!(report.trajectory.t.len(), 51);
/// ```
pub fn run(s: &Scenario) -> Result<RunReport, ScenarioError> {
    check_name(&s.name)?;
    with_setup(s, RunJob)
}

struct RunJob;

impl WithSetup for RunJob {
    type Output = RunReport;

    fn call<M: ScenarioPlant, const D: usize>(
        self,
        s: &Scenario,
        setup: Setup<M, D>,
    ) -> Result<RunReport, ScenarioError>
    where
        DefaultAllocator: JointAllocator<M::Dim, D>,
        OVector<f64, M::Dim>: Send + Sync,
    {
        let mut report = RunReport {
            name: s.name.clone(),
            x_d: s.target.x.clone(),
            parameters: parameters(s),
            error: None,
            notes: Vec::new(),
            hypotheses: Vec::new(),
            final_q: Vec::new(),
            final_tool: Vec::new(),
            final_error: None,
            target_distance: None,
            settling_time: None,
            max_constraint_drift: None,
            energy_monotone: None,
            equilibria: Vec::new(),
            components: Vec::new(),
            trajectory: Trajectory::default(),
        };
        let mut surface_curve = Vec::new();
        if let Some(surface) = &setup.surface {
            if D == 2 {
                surface_curve = sample_curve(surface);
            }
            let phi_target = surface.phi(&setup.reg.target);
            if phi_target.is_nan() || phi_target.abs() > 1e-9 {
                report.notes.push(format!(
                    "the target {:?} is not on the surface (Phi(x_d) = {phi_target:.3e}), so \
                     Theorem 3.4 does not apply",
                    s.target.x
                ));
            }
        }
        if let Some(distance) = M::unreachable(&setup) {
            report.target_distance = Some(distance);
            report.notes.push(format!(
                "the target {:?} is outside the workspace: the closest reachable point is \
                 {distance:.3e} m away, so the tool cannot reach it",
                s.target.x
            ));
        }
        let result = setup.simulate_from(&setup.q0, &setup.v0);
        if s.analysis.equilibria {
            M::analyze(s, &setup, &mut report);
        }
        let sim = match result {
            Ok(sim) => sim,
            Err(e) => {
                report.error = Some(e.to_string());
                return Ok(report);
            }
        };
        let last = sim.last();
        report.final_q = reported(s, &last.q)
            .into_iter()
            .map(|x| wrap_if(s, x))
            .collect();
        report.final_tool = last.tool.iter().copied().collect();
        report.final_error = Some(sim.final_error());
        if let Some(d) = report.target_distance {
            report.notes.push(format!(
                "the tool ended {:.3e} m from the unreachable target, {:.3e} m beyond the \
                 workspace's closest point ({d:.3e} m away)",
                sim.final_error(),
                sim.final_error() - d
            ));
        }
        report.settling_time = sim.settling();
        report.max_constraint_drift = sim.max_constraint_drift();
        report.energy_monotone = Some(sim.energy_monotone());
        report.trajectory = trajectory(s, &setup.system, &sim, surface_curve);
        Ok(report)
    }
}

pub(crate) fn wrap_if(s: &Scenario, x: f64) -> f64 {
    if is_planar(s) { wrap_angle(x) } else { x }
}

fn sample_curve<const D: usize>(surface: &AnySurface<D>) -> Vec<[f64; 2]> {
    // the zero set of Φ in the plane, by bisection along 720 rays from the centre
    let center = match surface {
        AnySurface::Sphere(s) => [s.center[0], s.center[1]],
        AnySurface::Ellipsoid(e) => [e.center[0], e.center[1]],
        AnySurface::Plane(_) => [0.0, 0.0],
    };
    let phi = |x: f64, y: f64| {
        let mut p = SVector::<f64, D>::zeros();
        p[0] = x;
        p[1] = y;
        surface.phi(&p)
    };
    let mut pts = Vec::new();
    for k in 0..=720 {
        let a = 2.0 * std::f64::consts::PI * k as f64 / 720.0;
        let (dx, dy) = (a.cos(), a.sin());
        let (mut lo, mut hi) = (0.0, 5.0);
        let f0 = phi(center[0], center[1]);
        if f0.signum() == phi(center[0] + hi * dx, center[1] + hi * dy).signum() {
            continue;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if phi(center[0] + mid * dx, center[1] + mid * dy).signum() == f0.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        pts.push([center[0] + lo * dx, center[1] + lo * dy]);
    }
    pts
}

fn trajectory<M: Model, const D: usize>(
    s: &Scenario,
    system: &M,
    sim: &SimulationOf<M::Dim, D>,
    surface_curve: Vec<[f64; 2]>,
) -> Trajectory
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    let mut tr = Trajectory {
        surface_curve,
        ..Trajectory::default()
    };
    for sample in &sim.samples {
        tr.t.push(sample.t);
        tr.q.push(reported(s, &sample.q));
        tr.v.push(reported(s, &sample.v));
        tr.tool.push(sample.tool.iter().copied().collect());
        let mut poly = vec![[0.0; 3]];
        let last_z = system.with_links(&sample.q, |links| {
            poly.extend(
                links
                    .iter()
                    .skip(1)
                    .map(|l| [l.position[0], l.position[1], l.position[2]]),
            );
            links.last().map_or(0.0, |l| l.position[2])
        });
        let x = sample.tool;
        let mut tip = [0.0; 3];
        for (i, t) in tip.iter_mut().enumerate().take(D) {
            *t = x[i];
        }
        if D == 2 {
            // planar: the tool lies in the arm's plane
            tip[2] = last_z;
        }
        poly.push(tip);
        tr.joints.push(poly);
        tr.potential.push(sample.potential);
        tr.energy.push(sample.energy);
        tr.psi.push(sample.psi);
        tr.control.push(sample.control);
    }
    let mut csv = Vec::new();
    if sim.write_csv(&mut csv).is_ok() {
        tr.csv = String::from_utf8(csv).unwrap_or_default();
    }
    tr
}

/// Finds and classifies the closed loop's equilibria (critical points of `V`, or of `V|N`),
/// and records the hypotheses that fail; a failed analysis is a note.
pub(crate) fn analyze_equilibria<const N: usize, const D: usize>(
    s: &Scenario,
    setup: &Setup<Lagrangian<N>, D>,
    report: &mut RunReport,
) {
    use covariant_control::equilibria::{analyze_regulator, analyze_regulator_constrained};
    use covariant_control::singular::Starts;
    let grid = s.analysis.grid.max(1);
    let options = covariant_control::EquilibriumOptions {
        starts: if N <= 2 {
            Starts::Grid { per_axis: grid }
        } else {
            Starts::Kronecker { count: grid * grid }
        },
        ..Default::default()
    };
    let analysis = match (s.controller.kind, &setup.surface) {
        (ControllerKind::Constrained, Some(surface)) => {
            analyze_regulator_constrained(&setup.reg, setup.system.metric(), surface, &options)
        }
        _ => analyze_regulator(&setup.reg, setup.system.metric(), &options),
    };
    let analysis = match analysis {
        Ok(a) => a,
        Err(e) => {
            report
                .notes
                .push(format!("equilibrium analysis failed: {e}"));
            return;
        }
    };
    report.equilibria = analysis
        .equilibria
        .iter()
        .map(|e| EquilibriumRow {
            q: reported(s, &e.q)
                .into_iter()
                .map(|x| wrap_if(s, x))
                .collect(),
            tool: e.tool.iter().copied().collect(),
            morse_index: e.morse_index,
            kind: e.kind,
            spurious: e.spurious,
        })
        .collect();
    report.hypotheses = analysis
        .hypotheses
        .failures
        .iter()
        .map(|f| Finding {
            summary: f.to_string(),
            points: f.points().iter().map(|q| q.as_slice().to_vec()).collect(),
        })
        .collect();
    report.components = analysis
        .components
        .iter()
        .map(|c| ComponentRow {
            dimension: c.dimension,
            morse_index: c.morse_index,
            value: c.value,
            spurious: c.spurious,
            members: c.members.clone(),
        })
        .collect();
}
