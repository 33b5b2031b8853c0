//! Figures of the geometry layer that `covariant reproduce` draws beside the paper's runs: the
//! long-time energy error of Dormand-Prince against the symplectic Gauss-Legendre method on a
//! torus geodesic, a geodesic of S² through both poles, switching charts in an atlas, and
//! light rays and a precessing orbit around a Schwarzschild black hole.

use crate::figures::{
    FigureError, OrbitCircle, SphereCircle, orbit_plane, sphere_charts, time_series,
};
use covariant_geom::atlas::{AtlasGeodesic, integrate_on_atlas};
use covariant_geom::connection::Geodesic;
use covariant_geom::integrate::{IntegrateOptions, Method, integrate_with};
use covariant_geom::spaces::{EmbeddedTorus, Schwarzschild, TwoChartAtlas};
use covariant_geom::{Atlas, Metric};
use nalgebra::{SVector, Vector2};
use std::f64::consts::{FRAC_PI_2, TAU};
use std::fmt;
use std::path::{Path, PathBuf};

/// What can go wrong when computing or drawing these figures.
#[derive(Debug)]
pub enum GeometryFigureError {
    /// An integration or a chart transition failed.
    Computation {
        /// Which figure.
        figure: &'static str,
        /// The library's message.
        message: String,
    },
    /// Drawing or writing failed.
    Figure(FigureError),
}

impl fmt::Display for GeometryFigureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GeometryFigureError::Computation { figure, message } => {
                write!(f, "figure {figure}: {message}")
            }
            GeometryFigureError::Figure(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for GeometryFigureError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            GeometryFigureError::Figure(e) => Some(e),
            GeometryFigureError::Computation { .. } => None,
        }
    }
}

impl From<FigureError> for GeometryFigureError {
    fn from(e: FigureError) -> Self {
        GeometryFigureError::Figure(e)
    }
}

fn computation(figure: &'static str) -> impl Fn(String) -> GeometryFigureError {
    move |message| GeometryFigureError::Computation { figure, message }
}

/// One long run of the energy figure: its legend name, the relative energy error
/// `|E(t) − E(0)| / E(0)` (the largest in each time bin) and the accepted steps.
#[derive(Clone, Debug, PartialEq)]
pub struct EnergyRun {
    /// The method, as the legend names it.
    pub name: String,
    /// The largest relative energy error in each bin.
    pub error: Vec<f64>,
    /// Accepted steps.
    pub steps: usize,
}

/// The torus geodesic of the long-time energy figure: the torus of revolution `R = 2, r = 1`,
/// from `q₀ = (0, 0.3)` with `v₀ = (0.3, 0.8)` to `t1`, by each method, with the relative
/// energy error `|E − E₀| / E₀`, `E = ½ g(v, v)`, at every step, kept as the largest in each of
/// `bins` equal time bins. Returns the bin end times and the runs.
///
/// # Errors
/// [`GeometryFigureError::Computation`] if an integration fails.
///
/// # Example
/// ```
/// use covariant_app::geometry::torus_energy_errors;
/// use covariant_geom::integrate::Method;
/// let (t, runs) = torus_energy_errors(&[("GL", Method::gauss_legendre(0.35))], 100.0, 10).unwrap();
/// assert_eq!(t.len(), 10);
/// // symplectic: the energy error stays small and bounded
/// assert!(runs[0].error.iter().all(|&e| e < 1e-7));
/// ```
pub fn torus_energy_errors(
    methods: &[(&str, Method)],
    t1: f64,
    bins: usize,
) -> Result<(Vec<f64>, Vec<EnergyRun>), GeometryFigureError> {
    let fail = computation("integrators-energy");
    if !(t1.is_finite() && t1 > 0.0 && bins > 0) {
        return Err(fail(format!(
            "the horizon must be positive and there must be bins, got {t1} and {bins}"
        )));
    }
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let (q0, v0) = (Vector2::new(0.0, 0.3), Vector2::new(0.3, 0.8));
    let energy = |q: &Vector2<f64>, v: &Vector2<f64>| {
        torus
            .at(q)
            .map(|g| 0.5 * (g * v).dot(v))
            .map_err(|e| fail(e.to_string()))
    };
    let e0 = energy(&q0, &v0)?;
    let width = t1 / bins as f64;
    let times: Vec<f64> = (1..=bins).map(|k| width * k as f64).collect();
    let mut runs = Vec::new();
    for (name, method) in methods {
        let mut error = vec![0.0f64; bins];
        let mut bad = None;
        let stats = integrate_with(
            &Geodesic(&torus),
            &q0,
            &v0,
            &IntegrateOptions::new(*method, t1),
            &mut |s| match energy(s.q1, s.v1) {
                Ok(e) => {
                    let k = ((s.t1 / width) as usize).min(bins - 1);
                    error[k] = error[k].max((e - e0).abs() / e0);
                }
                Err(e) => bad = Some(e),
            },
        )
        .map_err(|e| fail(e.to_string()))?;
        if let Some(e) = bad {
            return Err(e);
        }
        runs.push(EnergyRun {
            name: (*name).to_string(),
            error,
            steps: stats.accepted,
        });
    }
    Ok((times, runs))
}

/// A geodesic of the unit sphere through both poles, in the atlas of two spherical charts
/// (about the z axis, chart 0, and about the x axis, chart 1): from the equator point
/// `(1, 0, 0)` heading north with unit speed, for `turns` turns (at least one), sampled every
/// `dt` and at the end. Returns each sample as a point of `R³` with its chart, and the distance
/// in `R³` between the end (after `turns` turns) and the start.
///
/// # Errors
/// [`GeometryFigureError::Computation`] if the integration or a transition fails.
///
/// # Example
/// ```
/// use covariant_app::geometry::pole_to_pole_geodesic;
/// let (points, charts, closure) = pole_to_pole_geodesic(1, 0.01).unwrap();
/// assert!(charts.contains(&0) && charts.contains(&1));
/// assert!(points.iter().any(|p| p[2] > 0.999)); // through the north pole
/// assert!(closure < 1e-8);
/// ```
#[allow(clippy::type_complexity)]
pub fn pole_to_pole_geodesic(
    turns: usize,
    dt: f64,
) -> Result<(Vec<[f64; 3]>, Vec<usize>, f64), GeometryFigureError> {
    let fail = computation("sphere-chart-switch");
    let atlas = TwoChartAtlas::sphere_spherical(1.0);
    let q0 = Vector2::new(FRAC_PI_2, 0.0);
    let v0 = Vector2::new(-1.0, 0.0);
    let t1 = TAU * turns.max(1) as f64;
    let opts = IntegrateOptions::new(Method::dopri5(1e-12), t1).sampled_every(dt);
    let traj = integrate_on_atlas(&AtlasGeodesic(&atlas), 0, &q0, &v0, &opts)
        .map_err(|e| fail(e.to_string()))?;
    let mut points = Vec::with_capacity(traj.len());
    for i in 0..traj.len() {
        // to chart 0, whose embedding (sin θ cos φ, sin θ sin φ, cos θ) is smooth at its poles
        let q = match traj.chart[i] {
            0 => traj.q[i],
            c => {
                atlas
                    .transition(c, 0, &traj.q[i], &Vector2::zeros())
                    .map_err(|e| fail(e.to_string()))?
                    .0
            }
        };
        let (st, ct) = q[0].sin_cos();
        let (sp, cp) = q[1].sin_cos();
        points.push([st * cp, st * sp, ct]);
    }
    // the last sample is at t1 exactly: `turns` turns
    let (p, s) = (points[points.len() - 1], points[0]);
    let closure = ((p[0] - s[0]).powi(2) + (p[1] - s[1]).powi(2) + (p[2] - s[2]).powi(2)).sqrt();
    Ok((points, traj.chart.clone(), closure))
}

/// A light ray of the relativity figure: its impact parameter and deflection, and its path in
/// the equatorial plane.
#[derive(Clone, Debug, PartialEq)]
pub struct RayPath {
    /// The impact parameter `b = L / E`, in units of `M`.
    pub b: f64,
    /// The angle between its directions of motion at its ends (from `r = 100 M` and back).
    pub deflection: f64,
    /// `(x, y) = r (cos φ, sin φ)`, in units of `M`.
    pub points: Vec<[f64; 2]>,
}

/// The bound orbit of the relativity figure.
#[derive(Clone, Debug, PartialEq)]
pub struct PrecessingOrbit {
    /// Semi-latus rectum `p = a (1 − e²)`, in units of `M`.
    pub p: f64,
    /// Eccentricity.
    pub e: f64,
    /// The periapsis advance per orbit measured along the integrated orbit.
    pub advance: f64,
    /// The exact advance ([`Schwarzschild::periapsis_advance`]).
    pub exact: f64,
    /// `(x, y) = r (cos φ, sin φ)`, in units of `M`.
    pub points: Vec<[f64; 2]>,
}

/// The data of the relativity figure, around the black hole of mass `M = 1`: light rays of
/// impact parameters `b` sent in from `r = 100 M` and followed out again
/// ([`Schwarzschild::light_ray`], sampled every `0.05 M` of affine parameter), and the bound
/// orbit `p = 12 M`, `e = 0.5` over three radial periods ([`Schwarzschild::bound_orbit`],
/// sampled every `0.5 M` of proper time), both by DOP853 at `rtol = 1e-12`.
///
/// # Errors
/// [`GeometryFigureError::Computation`] for an impact parameter at or below the capture value
/// `3√3 M` or a failed integration.
///
/// # Example
/// ```
/// use covariant_app::geometry::schwarzschild_orbits;
/// let (rays, orbit) = schwarzschild_orbits(&[8.0]).unwrap();
/// assert!(rays[0].deflection > 4.0 / 8.0); // stronger than the weak-field 4M/b this close
/// assert!((orbit.advance - orbit.exact).abs() < 1e-8);
/// ```
pub fn schwarzschild_orbits(
    impact_parameters: &[f64],
) -> Result<(Vec<RayPath>, PrecessingOrbit), GeometryFigureError> {
    let fail = computation("relativity-orbits");
    let bh = Schwarzschild::new(1.0);
    let plane = |q: &SVector<f64, 4>| {
        let (s, c) = q[3].sin_cos();
        [q[1] * c, q[1] * s]
    };
    let mut rays = Vec::new();
    for &b in impact_parameters {
        let ray = bh
            .light_ray(b, 100.0, 1e-12, Some(0.05))
            .map_err(|e| fail(e.to_string()))?;
        rays.push(RayPath {
            b,
            deflection: ray.deflection,
            points: ray.trajectory.q.iter().map(plane).collect(),
        });
    }
    let (p, e) = (12.0, 0.5);
    let orbit = bh
        .bound_orbit(p, e, 3.0, 1e-12, Some(0.5))
        .map_err(|e| fail(e.to_string()))?;
    let orbit = PrecessingOrbit {
        p,
        e,
        advance: orbit.advance,
        exact: bh.periapsis_advance(p, e),
        points: orbit.trajectory.q.iter().map(plane).collect(),
    };
    Ok((rays, orbit))
}

/// Writes `integrators-energy`, `sphere-chart-switch` and `relativity-orbits` (SVG and PNG)
/// into `dir` and returns their paths without extension.
///
/// # Errors
/// A failed computation or an unwritable figure.
pub fn write_geometry_figures(dir: &Path) -> Result<Vec<PathBuf>, GeometryFigureError> {
    let mut written = Vec::new();
    let (t1, bins) = (1.0e4, 400);
    let (t, runs) = torus_energy_errors(
        &[
            ("DP 1e-10", Method::dopri5(1e-10)),
            ("DP 1e-11", Method::dopri5(1e-11)),
            ("GL h 0.35", Method::gauss_legendre(0.35)),
        ],
        t1,
        bins,
    )?;
    let names: Vec<String> = runs
        .iter()
        .map(|r| format!("{}: {} steps", r.name, r.steps))
        .collect();
    let series: Vec<(&str, &[f64])> = names
        .iter()
        .zip(&runs)
        .map(|(n, r)| (n.as_str(), r.error.as_slice()))
        .collect();
    let p = dir.join("integrators-energy");
    time_series(
        &p,
        "Torus geodesic: energy error, Dormand-Prince (DP) vs Gauss-Legendre (GL)",
        &t,
        &series,
        &format!("max |E − E₀| / E₀ per {} s", t1 / bins as f64),
        true,
    )?;
    written.push(p);

    let turns = 10;
    let (points, charts, closure) = pole_to_pole_geodesic(turns, 0.01)?;
    let one_turn = (TAU / 0.01).ceil() as usize + 1;
    let h = 0.5; // a chart of spherical coordinates is left where sin θ < 1/2
    let z = (1.0f64 - h * h).sqrt();
    // chart 0 is about the z axis, chart 1 about the x axis
    let circles: Vec<SphereCircle> = [([0.0, 0.0, 1.0], 0), ([1.0, 0.0, 0.0], 1)]
        .into_iter()
        .flat_map(|(axis, chart)| {
            [z, -z].map(|height| SphereCircle {
                axis,
                height,
                chart,
            })
        })
        .collect();
    let p = dir.join("sphere-chart-switch");
    sphere_charts(
        &p,
        "A geodesic of S² through both poles, switching charts",
        &points[..one_turn.min(points.len())],
        &charts[..one_turn.min(charts.len())],
        &["spherical about z", "spherical about x"],
        &circles,
        "sin θ = ½: leave chart",
        &format!(
            "one turn shown; after {turns} turns the geodesic is back at its start to {closure:.1e}"
        ),
    )?;
    written.push(p);

    let (rays, orbit) = schwarzschild_orbits(&[5.3, 6.0, 8.0, 12.0])?;
    let labels: Vec<String> = rays
        .iter()
        .map(|r| {
            format!(
                "light, b = {}M: bent {:.1}°",
                r.b,
                r.deflection.to_degrees()
            )
        })
        .chain(std::iter::once(format!(
            "p = {}M, e = {}: +{:.2}°/orbit",
            orbit.p,
            orbit.e,
            orbit.advance.to_degrees()
        )))
        .collect();
    let mut paths: Vec<(&str, &[[f64; 2]])> = rays
        .iter()
        .zip(&labels)
        .map(|(r, l)| (l.as_str(), r.points.as_slice()))
        .collect();
    paths.push((labels[rays.len()].as_str(), orbit.points.as_slice()));
    let p = dir.join("relativity-orbits");
    orbit_plane(
        &p,
        "Schwarzschild black hole (M = 1): light bending and perihelion precession",
        &paths,
        &[
            OrbitCircle {
                label: "horizon r = 2M",
                radius: 2.0,
                filled: true,
            },
            OrbitCircle {
                label: "photon sphere r = 3M",
                radius: 3.0,
                filled: false,
            },
        ],
        26.0,
        &format!(
            "Geodesics by DOP853 (rtol 1e-12), kept null / g(u, u) = −1 by projection; rays from r = 100M. \
             Periapsis advance {:.3e} rad/orbit, closed form {:.3e}.",
            orbit.advance, orbit.exact
        ),
    )?;
    written.push(p);
    Ok(written)
}
