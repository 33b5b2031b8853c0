//! Atlases: manifolds covered by several charts, and the integrators that switch charts.
//!
//! One chart rarely covers a whole manifold: spherical coordinates on S² miss the poles, a
//! stereographic chart misses its centre of projection. An [`Atlas`] is a manifold with a
//! Riemannian metric given as several charts (numbered `0..charts()`), their transition maps,
//! and a rule for the chart to use at a point: each chart rates how well it serves a point
//! ([`Atlas::quality`]), and a chart is left when its rating falls below
//! [`Atlas::threshold`] for the chart that rates the point best ([`Atlas::choose`]).
//!
//! The integrators here ([`integrate_on_atlas`], [`exp_on_atlas`],
//! [`parallel_transport_on_atlas`]) run the single-chart methods of [`crate::integrate`] in the
//! current chart, and when an accepted step ends where the chart is no longer good they carry
//! the state to the chosen chart: the point by the transition map `φ`, the velocity (and any
//! transported vector) by its push-forward `Dφ(q) v`. Every sample of the result says which
//! chart it is in ([`Trajectory::chart`]). The built-in atlases of S² are in
//! [`crate::spaces::TwoChartAtlas`].
//!
//! Every method crosses chart switches but RATTLE:
//! - the explicit methods (RK4, Dormand-Prince 5(4) and 8(5,3)) restart in the new chart from the carried state;
//! - Gauss-Legendre and its conformal variant run on the system's Hamiltonian form in each chart
//!   ([`AtlasSystem::hamiltonian`]; [`AtlasGeodesic`] has one). At a switch the momentum is
//!   recomputed as `p = G(φ(q)) Dφ(q) v`, which is the cotangent lift `Dφ⁻ᵀ p` of the transition
//!   (the metric is one metric of the manifold): a symplectic map that keeps `H`, so the composed
//!   flow stays symplectic and keeps the method's order. The energy error is bounded within a
//!   chart but not in the number of switches: the modified Hamiltonian that the method
//!   conserves depends on the chart, so each switch moves it by `O(hᵖ)` (measured on a great
//!   circle of S², ten turns: the speed error of the tenth turn is about ten times the first's).
//!   A fixed step must be small enough that no step leaves a chart's domain from its good
//!   region (else [`IntegrateError::OutsideDomain`]);
//! - RATTLE is refused ([`IntegrateError::InvalidArgument`]): its constraint `Φ` is a function
//!   written in one chart's coordinates, which cannot follow the state into another chart (the
//!   same holds for a projection).

use crate::connection::LeviCivita;
use crate::error::GeomError;
use crate::hamiltonian::{HamiltonianSystem, free_phase_velocity};
use crate::integrate::{
    self, IntegrateError, IntegrateOptions, Method, SecondOrderSystem, Stats, Step, Trajectory,
};
use nalgebra::SVector;
use std::ops::ControlFlow;

/// A Riemannian manifold given by several charts with transition maps (see the module docs).
///
/// Charts are numbered `0..charts()`. The trait is object-safe and `f64`-only: the per-chart
/// metrics are written generically (as [`crate::Metric`]s) by the implementor, and reach the
/// integrators through [`Atlas::connection`].
pub trait Atlas<const N: usize> {
    /// The number of charts.
    fn charts(&self) -> usize;

    /// A short name of chart `chart`, used in errors.
    fn chart_name(&self, chart: usize) -> &'static str;

    /// `Ok` if `q` lies in the domain of chart `chart`.
    ///
    /// # Errors
    /// [`GeomError::OutsideDomain`] naming the chart and coordinate, or
    /// [`GeomError::InvalidArgument`] for a chart index out of range.
    fn check_domain(&self, chart: usize, q: &SVector<f64, N>) -> Result<(), GeomError>;

    /// How well chart `chart` serves the point `q` (given in that chart): larger is better, and
    /// below [`Atlas::threshold`] the integrators switch to another chart.
    fn quality(&self, chart: usize, q: &SVector<f64, N>) -> f64;

    /// The quality below which a chart is left.
    fn threshold(&self) -> f64;

    /// Carries the point `q` and the tangent vector `v` at it from chart `from` to chart `to`:
    /// `(φ(q), Dφ(q) v)` for the transition `φ` between them.
    ///
    /// # Errors
    /// If `q` is not in the overlap of the two charts, or an index is out of range.
    fn transition(
        &self,
        from: usize,
        to: usize,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), GeomError>;

    /// The Levi-Civita connection of the manifold's metric, in chart `chart`, at `q`.
    ///
    /// It does not check the chart's domain: the stages of a step may look slightly beyond it,
    /// where the metric's formula is still valid; accepted steps are checked by
    /// [`Atlas::check_domain`].
    ///
    /// # Errors
    /// If the metric is invalid at `q`, or the chart index is out of range.
    fn connection(&self, chart: usize, q: &SVector<f64, N>) -> Result<LeviCivita<N>, GeomError>;

    /// The chart to use at the point `q` of chart `chart`: `chart` itself while its quality is
    /// at least the threshold, otherwise the chart that rates the point best.
    ///
    /// # Errors
    /// If a transition fails.
    fn choose(&self, chart: usize, q: &SVector<f64, N>) -> Result<usize, GeomError> {
        if self.quality(chart, q) >= self.threshold() {
            return Ok(chart);
        }
        let mut best = (chart, self.quality(chart, q));
        for other in (0..self.charts()).filter(|&c| c != chart) {
            if let Ok((p, _)) = self.transition(chart, other, q, &SVector::zeros()) {
                let rating = self.quality(other, &p);
                if rating > best.1 {
                    best = (other, rating);
                }
            }
        }
        Ok(best.0)
    }
}

/// The error of a chart index out of range.
pub(crate) fn bad_chart(chart: usize, charts: usize) -> GeomError {
    GeomError::InvalidArgument {
        name: "chart",
        reason: format!("chart index {chart} is out of range (the atlas has {charts} charts)"),
    }
}

/// A second-order system `q'' = a(t, q, v)` on a manifold given by an [`Atlas`]: its
/// acceleration in each chart.
pub trait AtlasSystem<const N: usize> {
    /// The error the right-hand side can report.
    type Error: std::error::Error + 'static;

    /// The atlas the system lives on.
    fn atlas(&self) -> &dyn Atlas<N>;

    /// The acceleration in chart `chart`.
    fn acceleration(
        &self,
        chart: usize,
        t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Self::Error>;

    /// The system in Hamiltonian form in every chart, if it has one; the symplectic methods
    /// need it. `None` by default.
    fn hamiltonian(&self) -> Option<&dyn AtlasHamiltonian<N, Error = Self::Error>> {
        None
    }
}

/// An [`AtlasSystem`] in Hamiltonian form `(q, p)` in each chart: [`HamiltonianSystem`] with
/// the chart as an argument (see its methods for the meaning of each).
pub trait AtlasHamiltonian<const N: usize> {
    /// The error the system can report.
    type Error: std::error::Error + 'static;

    /// The momentum `p = G(q) v` in chart `chart`.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    fn momentum(
        &self,
        chart: usize,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Self::Error>;

    /// The velocity `v = G(q)⁻¹ p` in chart `chart`.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    fn velocity(
        &self,
        chart: usize,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, Self::Error>;

    /// The phase-space velocity `(∂H/∂p, −∂H/∂q + F)` in chart `chart`, without damping.
    ///
    /// # Errors
    /// If the system cannot be evaluated there.
    #[allow(clippy::type_complexity)]
    fn phase_velocity(
        &self,
        chart: usize,
        t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), Self::Error>;

    /// The energy `H(q, p)` in chart `chart`.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    fn energy(
        &self,
        chart: usize,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<f64, Self::Error>;

    /// The rate `k ≥ 0` of a linear damping force `−k p`; 0 by default.
    fn damping(&self) -> f64 {
        0.0
    }
}

/// The geodesic equation `q'' = −Γ(q', q')` of an atlas's metric, in every chart.
#[derive(Clone, Copy)]
pub struct AtlasGeodesic<'a, const N: usize>(pub &'a dyn Atlas<N>);

impl<const N: usize> AtlasSystem<N> for AtlasGeodesic<'_, N> {
    type Error = GeomError;
    fn atlas(&self) -> &dyn Atlas<N> {
        self.0
    }
    fn acceleration(
        &self,
        chart: usize,
        _t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        crate::metric::check_velocity(q, v)?;
        Ok(-self.0.connection(chart, q)?.gamma_vv(v))
    }
    fn hamiltonian(&self) -> Option<&dyn AtlasHamiltonian<N, Error = GeomError>> {
        Some(self)
    }
}

/// The geodesic flow `H = ½ pᵀ G⁻¹ p` in every chart of the atlas.
impl<const N: usize> AtlasHamiltonian<N> for AtlasGeodesic<'_, N> {
    type Error = GeomError;
    fn momentum(
        &self,
        chart: usize,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        Ok(self.0.connection(chart, q)?.flat(v))
    }
    fn velocity(
        &self,
        chart: usize,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        Ok(self.0.connection(chart, q)?.sharp(p))
    }
    fn phase_velocity(
        &self,
        chart: usize,
        _t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), GeomError> {
        Ok(free_phase_velocity(&self.0.connection(chart, q)?, p))
    }
    fn energy(
        &self,
        chart: usize,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<f64, GeomError> {
        Ok(0.5 * self.0.connection(chart, q)?.sharp(p).dot(p))
    }
}

/// An [`AtlasSystem`] seen in one chart, as the single-chart integrators need it, with its
/// Hamiltonian form in that chart if it has one.
struct InChart<'a, S: AtlasSystem<N> + ?Sized, const N: usize> {
    system: &'a S,
    chart: usize,
    form: Option<FormInChart<'a, S::Error, N>>,
}

impl<'a, S: AtlasSystem<N> + ?Sized, const N: usize> InChart<'a, S, N> {
    fn new(system: &'a S, chart: usize) -> Self {
        let form = system.hamiltonian().map(|form| FormInChart { form, chart });
        InChart {
            system,
            chart,
            form,
        }
    }
}

impl<S: AtlasSystem<N> + ?Sized, const N: usize> SecondOrderSystem<SVector<f64, N>>
    for InChart<'_, S, N>
{
    type Error = S::Error;
    #[inline]
    fn acceleration(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, S::Error> {
        self.system.acceleration(self.chart, t, q, v)
    }
    fn check_domain(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        self.system.atlas().check_domain(self.chart, q)
    }
    fn hamiltonian(&self) -> Option<&dyn HamiltonianSystem<SVector<f64, N>, Error = S::Error>> {
        self.form.as_ref().map(|f| f as _)
    }
}

/// The Hamiltonian form of an [`AtlasSystem`] seen in one chart.
struct FormInChart<'a, E, const N: usize> {
    form: &'a dyn AtlasHamiltonian<N, Error = E>,
    chart: usize,
}

impl<E: std::error::Error + 'static, const N: usize> HamiltonianSystem<SVector<f64, N>>
    for FormInChart<'_, E, N>
{
    type Error = E;
    fn momentum(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> Result<SVector<f64, N>, E> {
        self.form.momentum(self.chart, q, v)
    }
    fn velocity(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> Result<SVector<f64, N>, E> {
        self.form.velocity(self.chart, q, p)
    }
    fn phase_velocity(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), E> {
        self.form.phase_velocity(self.chart, t, q, p)
    }
    fn energy(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> Result<f64, E> {
        self.form.energy(self.chart, q, p)
    }
    fn damping(&self) -> f64 {
        self.form.damping()
    }
}

/// Integrates an [`AtlasSystem`] from `(opts.t0, q0, v0)`, with `q0, v0` in chart `chart`,
/// switching charts as described in the module docs, and hands every accepted step, with the
/// chart it was taken in, to `observer`. Returns the counters and the final `(chart, q, v)`.
///
/// # Errors
/// As [`integrate::integrate`], plus [`IntegrateError::ChartSwitch`] if a transition fails, and
/// [`IntegrateError::InvalidArgument`] for a chart out of range, a projection or RATTLE and its
/// constraint (both are written in one chart and cannot follow the switches), or a symplectic
/// method on a system without [`AtlasSystem::hamiltonian`].
#[allow(clippy::type_complexity)]
pub fn integrate_on_atlas_with<S, const N: usize>(
    system: &S,
    chart: usize,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    opts: &IntegrateOptions<'_, SVector<f64, N>>,
    observer: &mut dyn FnMut(Step<'_, SVector<f64, N>>, usize),
) -> Result<(Stats, (usize, SVector<f64, N>, SVector<f64, N>)), IntegrateError<S::Error>>
where
    S: AtlasSystem<N> + ?Sized,
{
    let atlas = system.atlas();
    if chart >= atlas.charts() {
        return Err(IntegrateError::InvalidArgument(
            bad_chart(chart, atlas.charts()).to_string(),
        ));
    }
    if opts.projection.is_some() {
        return Err(IntegrateError::InvalidArgument(
            "a projection cannot be combined with chart switching".into(),
        ));
    }
    if matches!(opts.method, Method::Rattle { .. }) || opts.constraint.is_some() {
        return Err(IntegrateError::InvalidArgument(
            "RATTLE cannot cross a chart switch: its constraint Φ is written in the \
             coordinates of one chart and cannot follow the state into another"
                .into(),
        ));
    }
    let switch = |t: f64, from: usize, q: &SVector<f64, N>, v: &SVector<f64, N>| {
        let to = atlas
            .choose(from, q)
            .map_err(|source| IntegrateError::ChartSwitch { t, source })?;
        if to == from {
            return Ok((from, *q, *v));
        }
        let (p, w) = atlas
            .transition(from, to, q, v)
            .map_err(|source| IntegrateError::ChartSwitch { t, source })?;
        Ok((to, p, w))
    };
    atlas
        .check_domain(chart, q0)
        .map_err(|source| IntegrateError::OutsideDomain { t: opts.t0, source })?;
    let (mut chart, mut q, mut v) = switch(opts.t0, chart, q0, v0)?;
    let mut t = opts.t0;
    let mut stats = Stats::default();
    loop {
        let segment = IntegrateOptions { t0: t, ..*opts };
        let mut end = (t, q, v);
        let in_chart = InChart::new(system, chart);
        let (s, stopped) = integrate::drive(&in_chart, &q, &v, &segment, true, &mut |step| {
            observer(step, chart);
            end = (step.t1, *step.q1, *step.v1);
            if atlas.quality(chart, step.q1) < atlas.threshold() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })?;
        stats.accepted += s.accepted;
        stats.rejected += s.rejected;
        stats.evaluations += s.evaluations;
        if !stopped {
            return Ok((stats, (chart, end.1, end.2)));
        }
        (chart, q, v) = switch(end.0, chart, &end.1, &end.2)?;
        if end.0 >= opts.t1 {
            // the final state, in the chart the atlas chooses for it
            return Ok((stats, (chart, q, v)));
        }
        t = end.0;
    }
}

/// Integrates an [`AtlasSystem`] like [`integrate_on_atlas_with`] and records a [`Trajectory`]
/// (every step, or on the grid `opts.sample_dt`), each sample with its chart.
///
/// # Example
/// ```
/// use covariant_geom::Atlas;
/// use covariant_geom::atlas::{AtlasGeodesic, integrate_on_atlas};
/// use covariant_geom::integrate::{IntegrateOptions, Method};
/// use covariant_geom::spaces::TwoChartAtlas;
/// use nalgebra::Vector2;
/// use std::f64::consts::{FRAC_PI_2, PI};
/// // A meridian of the unit sphere through the north pole, in spherical coordinates about the
/// // z axis (chart 0) and about the x axis (chart 1) near the poles.
/// let s2 = TwoChartAtlas::sphere_spherical(1.0);
/// let opts = IntegrateOptions::new(Method::dopri5(1e-11), 3.0).sampled_every(0.5);
/// let traj = integrate_on_atlas(&AtlasGeodesic(&s2), 0, &Vector2::new(FRAC_PI_2, 0.0), &Vector2::new(-1.0, 0.0), &opts).unwrap();
/// assert_eq!(traj.chart[0], 0);
/// assert!(traj.chart.contains(&1)); // switched near the pole
/// // past the pole: colatitude 3 − π/2, longitude π (in chart 0)
/// let i = traj.len() - 1;
/// let (q, _) = match traj.chart[i] {
///     0 => (traj.q[i], traj.v[i]),
///     c => s2.transition(c, 0, &traj.q[i], &traj.v[i]).unwrap(),
/// };
/// assert!((q[0] - (3.0 - FRAC_PI_2)).abs() < 1e-8 && (q[1].abs() - PI).abs() < 1e-8);
/// ```
///
/// # Errors
/// As [`integrate_on_atlas_with`].
pub fn integrate_on_atlas<S, const N: usize>(
    system: &S,
    chart: usize,
    q0: &SVector<f64, N>,
    v0: &SVector<f64, N>,
    opts: &IntegrateOptions<'_, SVector<f64, N>>,
) -> Result<Trajectory<SVector<f64, N>>, IntegrateError<S::Error>>
where
    S: AtlasSystem<N> + ?Sized,
{
    let mut sampler = integrate::Sampler::new(opts)?;
    let (stats, _) = integrate_on_atlas_with(system, chart, q0, v0, opts, &mut |step, c| {
        sampler.record(&step, c)
    })?;
    sampler.finish(stats)
}

/// The exponential map on an atlas: `exp_q(v) = c(1)` for the geodesic with `c(0) = q`,
/// `c'(0) = v` (`q`, `v` in chart `chart`), integrated at relative tolerance `rtol` by the
/// method [`integrate::Method::adaptive`] picks, with chart switching. Returns the chart of the
/// end, the end point `c(1)` and the final velocity `c′(1)`, both in that chart.
///
/// # Example
/// ```
/// use covariant_geom::atlas::exp_on_atlas;
/// use covariant_geom::spaces::TwoChartAtlas;
/// use nalgebra::Vector2;
/// use std::f64::consts::{FRAC_PI_2, PI};
/// // From the equator heading north with speed 3: over the pole, to colatitude 3 − π/2 on the
/// // far side (longitude π), still heading away from the pole: θ′ = +3.
/// let s2 = TwoChartAtlas::sphere_spherical(1.0);
/// let (chart, p, v) = exp_on_atlas(&s2, 0, &Vector2::new(FRAC_PI_2, 0.0), &Vector2::new(-3.0, 0.0), 1e-11).unwrap();
/// assert_eq!(chart, 0);
/// assert!((p[0] - (3.0 - FRAC_PI_2)).abs() < 1e-8);
/// assert!((p[1].abs() - PI).abs() < 1e-8);
/// assert!((v - Vector2::new(3.0, 0.0)).norm() < 1e-8);
/// ```
///
/// # Errors
/// As [`integrate_on_atlas_with`].
#[allow(clippy::type_complexity)]
pub fn exp_on_atlas<const N: usize>(
    atlas: &dyn Atlas<N>,
    chart: usize,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    rtol: f64,
) -> Result<(usize, SVector<f64, N>, SVector<f64, N>), IntegrateError<GeomError>> {
    let opts = IntegrateOptions::new(integrate::Method::adaptive(rtol), 1.0);
    let (_, end) =
        integrate_on_atlas_with(&AtlasGeodesic(atlas), chart, q, v, &opts, &mut |_, _| {})?;
    Ok(end)
}

/// Parallel transport on an atlas of `w0` (in chart `chart`) along a curve from `t0` to `t1`:
/// solves `W' = −Γ(c', W)` by classical RK4 in `steps` steps, in the chart the atlas chooses
/// at the start of each step (carrying `W` by the push-forward of the transition when it
/// changes). The curve is given as `t ↦ (chart, c(t), c'(t))`, in any chart at each `t`; it is
/// carried into the transport's chart. Returns the final chart and vector.
///
/// # Example
/// ```
/// use covariant_geom::atlas::parallel_transport_on_atlas;
/// use covariant_geom::spaces::TwoChartAtlas;
/// use nalgebra::Vector2;
/// use std::f64::consts::{FRAC_PI_2, TAU};
/// // Around the equator (a geodesic) a vector comes back unchanged.
/// let s2 = TwoChartAtlas::sphere_spherical(1.0);
/// let curve = |t: f64| (0, Vector2::new(FRAC_PI_2, t), Vector2::new(0.0, 1.0));
/// let w0 = Vector2::new(1.0, 0.0);
/// let (chart, w) = parallel_transport_on_atlas(&s2, curve, 0.0, TAU, 0, &w0, 200).unwrap();
/// assert_eq!(chart, 0);
/// assert!((w - w0).norm() < 1e-10);
/// ```
///
/// # Errors
/// If a transition or the metric fails on the curve, or `steps == 0`.
pub fn parallel_transport_on_atlas<C, const N: usize>(
    atlas: &dyn Atlas<N>,
    curve: C,
    t0: f64,
    t1: f64,
    chart: usize,
    w0: &SVector<f64, N>,
    steps: usize,
) -> Result<(usize, SVector<f64, N>), GeomError>
where
    C: Fn(f64) -> (usize, SVector<f64, N>, SVector<f64, N>),
{
    if steps == 0 {
        return Err(GeomError::InvalidArgument {
            name: "steps",
            reason: "must be positive".into(),
        });
    }
    if chart >= atlas.charts() {
        return Err(bad_chart(chart, atlas.charts()));
    }
    // the curve's point and velocity in chart `c`
    let curve_in = |c: usize, t: f64| -> Result<(SVector<f64, N>, SVector<f64, N>), GeomError> {
        let (k, q, dq) = curve(t);
        if k == c {
            Ok((q, dq))
        } else {
            atlas.transition(k, c, &q, &dq)
        }
    };
    let (mut c, mut w) = (chart, *w0);
    let h = (t1 - t0) / steps as f64;
    for k in 0..steps {
        let t = t0 + h * k as f64;
        let (q, _) = curve_in(c, t)?;
        let next = atlas.choose(c, &q)?;
        if next != c {
            w = atlas.transition(c, next, &q, &w)?.1;
            c = next;
        }
        let mut rhs = |s: f64, w: &SVector<f64, N>| -> Result<SVector<f64, N>, GeomError> {
            let (q, dq) = curve_in(c, s)?;
            Ok(-atlas.connection(c, &q)?.gamma(&dq, w))
        };
        w = integrate::rk4_first_order_step(&mut rhs, t, &w, h)?;
    }
    Ok((c, w))
}
