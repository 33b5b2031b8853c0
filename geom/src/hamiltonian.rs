//! Mechanical systems in Hamiltonian form, for the structure-preserving integrators.
//!
//! A mechanical system on a chart with metric `G` and potential `U` has the Hamiltonian
//!
//! ```text
//! H(q, p) = ½ pᵀ G(q)⁻¹ p + U(q),     q' = ∂H/∂p = G⁻¹ p = v,
//! p' = −∂H/∂q + F = ½ vᵀ (∂G/∂q) v − ∇U + F,
//! ```
//!
//! with `p = G v` the momentum and `F` any further (non-conservative) force. It is not
//! separable (`G` depends on `q`), so the symplectic methods for it are implicit
//! ([`crate::integrate::Method::GaussLegendre`]). A linear damping force `−k v` (force `−k p`)
//! is declared apart ([`HamiltonianSystem::damping`]), so that the conformally symplectic
//! method can integrate it exactly.
//!
//! Only `G⁻¹ p` (the sharp map of the metric's factorization) and the metric's partial
//! derivatives are used: the formulas hold for indefinite metrics wherever the factorization of
//! [`LeviCivita`] exists.

use crate::chart::ScalarField;
use crate::connection::{Geodesic, LeviCivita};
use crate::error::GeomError;
use crate::integrate::{SecondOrderSystem, StateVector};
use crate::metric::Metric;
use nalgebra::SVector;

/// A second-order system in Hamiltonian form `(q, p)`: the phase-space vector field and the
/// Legendre map between velocity and momentum.
///
/// Object-safe and `f64`-only, on the state vector `V` (`SVector<f64, N>` or `DVector<f64>`);
/// the integrators reach it through [`SecondOrderSystem::hamiltonian`].
pub trait HamiltonianSystem<V: StateVector> {
    /// The error the system can report.
    type Error: std::error::Error + 'static;

    /// The momentum `p = G(q) v` of the velocity `v` at `q`.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    fn momentum(&self, q: &V, v: &V) -> Result<V, Self::Error>;

    /// The velocity `v = ∂H/∂p = G(q)⁻¹ p` of the momentum `p` at `q`.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    fn velocity(&self, q: &V, p: &V) -> Result<V, Self::Error>;

    /// The phase-space velocity `(q', p') = (∂H/∂p, −∂H/∂q + F(t, q, v))` at `(t, q, p)`,
    /// without the damping of [`HamiltonianSystem::damping`].
    ///
    /// # Errors
    /// If the system cannot be evaluated there.
    fn phase_velocity(&self, t: f64, q: &V, p: &V) -> Result<(V, V), Self::Error>;

    /// The energy `H(q, p)`.
    ///
    /// # Errors
    /// If the metric is invalid at `q`.
    fn energy(&self, q: &V, p: &V) -> Result<f64, Self::Error>;

    /// The rate `k ≥ 0` of a linear damping force `−k p` (acceleration `−k v`), integrated
    /// exactly by [`crate::integrate::Method::ConformalGaussLegendre`]; 0 by default.
    fn damping(&self) -> f64 {
        0.0
    }
}

/// The Legendre map `p = G(q) v`.
fn momentum_of<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError> {
    Ok(metric.at(q)? * v)
}

/// Its inverse `v = G(q)⁻¹ p`.
fn velocity_of<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError> {
    Ok(LeviCivita::at(metric, q)?.sharp(p))
}

/// The kinetic energy `½ pᵀ G(q)⁻¹ p`.
fn kinetic_of<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
) -> Result<f64, GeomError> {
    Ok(0.5 * velocity_of(metric, q, p)?.dot(p))
}

/// `p'` of the free motion: `½ vᵀ (∂ₗG) v` for each `l`, with `v = G⁻¹ p` (the geodesic flow of
/// one chart, and of each chart of an atlas).
pub(crate) fn free_phase_velocity<const N: usize>(
    lc: &LeviCivita<N>,
    p: &SVector<f64, N>,
) -> (SVector<f64, N>, SVector<f64, N>) {
    let v = lc.sharp(p);
    let dg = lc.partials();
    let dp = SVector::from_fn(|l, _| 0.5 * (dg[l] * v).dot(&v));
    (v, dp)
}

impl<G: Metric<N> + ?Sized, const N: usize> HamiltonianSystem<SVector<f64, N>> for Geodesic<'_, G> {
    type Error = GeomError;
    fn momentum(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        momentum_of(self.0, q, v)
    }
    fn velocity(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        velocity_of(self.0, q, p)
    }
    fn phase_velocity(
        &self,
        _t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), GeomError> {
        Ok(free_phase_velocity(&LeviCivita::at(self.0, q)?, p))
    }
    fn energy(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> Result<f64, GeomError> {
        kinetic_of(self.0, q, p)
    }
}

/// A mechanical system `q'' = −Γ(q', q') − G⁻¹ ∇U − k q'`: the motion in the metric `G` under
/// the potential `U` with linear damping `k ≥ 0`, as a [`SecondOrderSystem`] with a
/// Hamiltonian form `H = ½ pᵀ G⁻¹ p + U` (so every [`crate::integrate::Method`] applies).
///
/// # Example
/// ```
/// use covariant_geom::hamiltonian::Mechanical;
/// use covariant_geom::integrate::{IntegrateOptions, Method, integrate};
/// use covariant_geom::metric::Flat;
/// use covariant_geom::{Real, ScalarField};
/// use nalgebra::{SVector, Vector1};
/// struct Spring;
/// impl ScalarField<1> for Spring {
///     fn eval<T: Real>(&self, q: &SVector<T, 1>) -> T { q[0] * q[0] * 0.5 }
/// }
/// // the harmonic oscillator, by the symplectic 6th-order Gauss-Legendre method
/// let sys = Mechanical::new(&Flat, &Spring);
/// let opts = IntegrateOptions::new(Method::gauss_legendre(0.1), 10.0);
/// let traj = integrate(&sys, &Vector1::new(1.0), &Vector1::new(0.0), &opts).unwrap();
/// assert!((traj.last().1[0] - 10.0f64.cos()).abs() < 1e-8);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Mechanical<'a, G: ?Sized, U: ?Sized> {
    /// The metric (kinetic energy `½ vᵀ G v`).
    pub metric: &'a G,
    /// The potential energy.
    pub potential: &'a U,
    /// The damping rate `k ≥ 0`.
    pub damping: f64,
}

impl<'a, G: ?Sized, U: ?Sized> Mechanical<'a, G, U> {
    /// The undamped system.
    pub fn new(metric: &'a G, potential: &'a U) -> Self {
        Mechanical {
            metric,
            potential,
            damping: 0.0,
        }
    }

    /// With linear damping `−k v`.
    pub fn damped(mut self, k: f64) -> Self {
        self.damping = k;
        self
    }
}

impl<G, U, const N: usize> SecondOrderSystem<SVector<f64, N>> for Mechanical<'_, G, U>
where
    G: Metric<N> + ?Sized,
    U: ScalarField<N> + ?Sized,
{
    type Error = GeomError;
    fn acceleration(
        &self,
        _t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        let lc = LeviCivita::at(self.metric, q)?;
        let (_, du) = self.potential.differential(q);
        Ok(-lc.gamma_vv(v) - lc.sharp(&du) - v * self.damping)
    }
    fn check_domain(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        self.metric.check_domain(q)
    }
    fn hamiltonian(&self) -> Option<&dyn HamiltonianSystem<SVector<f64, N>, Error = GeomError>> {
        Some(self)
    }
}

impl<G, U, const N: usize> HamiltonianSystem<SVector<f64, N>> for Mechanical<'_, G, U>
where
    G: Metric<N> + ?Sized,
    U: ScalarField<N> + ?Sized,
{
    type Error = GeomError;
    fn momentum(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        momentum_of(self.metric, q, v)
    }
    fn velocity(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        velocity_of(self.metric, q, p)
    }
    fn phase_velocity(
        &self,
        _t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), GeomError> {
        let (v, dp) = free_phase_velocity(&LeviCivita::at(self.metric, q)?, p);
        let (_, du) = self.potential.differential(q);
        Ok((v, dp - du))
    }
    fn energy(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> Result<f64, GeomError> {
        let kinetic = kinetic_of(self.metric, q, p)?;
        Ok(kinetic + self.potential.value(q))
    }
    fn damping(&self) -> f64 {
        self.damping
    }
}

/// Any second-order system `q'' = a(t, q, v)` written in the momenta `p = G(q) v` of a metric
/// `G`: `q' = G⁻¹ p`, `p' = (D_v G) v + G a(t, q, v)`, so that the Gauss-Legendre and RATTLE
/// methods apply to it.
///
/// This is exact for any `a`. The methods are symplectic (and their energy error bounded) when
/// `a` is the mechanical `−Γ(v, v) − G⁻¹ ∇U`, for which `p' = ½ vᵀ (∂G) v − ∇U`; a control
/// torque or other force enters as the non-conservative part of `p'`. Prefer [`Mechanical`]
/// when the potential is at hand: it evaluates `p'` without the acceleration. `energy` is the
/// kinetic energy only (the adapter does not know the potential).
///
/// # Example
/// ```
/// use covariant_geom::connection::Geodesic;
/// use covariant_geom::hamiltonian::InMomenta;
/// use covariant_geom::integrate::{IntegrateOptions, Method, integrate};
/// use covariant_geom::spaces::EmbeddedTorus;
/// use nalgebra::Vector2;
/// // A torus geodesic given only by its acceleration, in the momenta of the torus metric,
/// // agrees with the geodesic's own Hamiltonian form.
/// let torus = EmbeddedTorus::new(2.0, 1.0);
/// let (q0, v0) = (Vector2::new(0.0, 0.3), Vector2::new(0.3, 0.8));
/// let opts = IntegrateOptions::new(Method::gauss_legendre(0.2), 5.0);
/// let a = integrate(&InMomenta::new(&Geodesic(&torus), &torus), &q0, &v0, &opts).unwrap();
/// let b = integrate(&Geodesic(&torus), &q0, &v0, &opts).unwrap();
/// assert!((a.last().1 - b.last().1).norm() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct InMomenta<'a, S: ?Sized, G: ?Sized> {
    /// The system.
    pub system: &'a S,
    /// The metric that defines the momenta.
    pub metric: &'a G,
}

impl<'a, S: ?Sized, G: ?Sized> InMomenta<'a, S, G> {
    /// `system` in the momenta of `metric`.
    pub fn new(system: &'a S, metric: &'a G) -> Self {
        InMomenta { system, metric }
    }
}

impl<S, G, const N: usize> SecondOrderSystem<SVector<f64, N>> for InMomenta<'_, S, G>
where
    S: SecondOrderSystem<SVector<f64, N>> + ?Sized,
    S::Error: From<GeomError>,
    G: Metric<N> + ?Sized,
{
    type Error = S::Error;
    fn acceleration(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, S::Error> {
        self.system.acceleration(t, q, v)
    }
    fn check_domain(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        self.system.check_domain(q)?;
        self.metric.check_domain(q)
    }
    fn hamiltonian(&self) -> Option<&dyn HamiltonianSystem<SVector<f64, N>, Error = S::Error>> {
        Some(self)
    }
}

impl<S, G, const N: usize> HamiltonianSystem<SVector<f64, N>> for InMomenta<'_, S, G>
where
    S: SecondOrderSystem<SVector<f64, N>> + ?Sized,
    S::Error: From<GeomError>,
    G: Metric<N> + ?Sized,
{
    type Error = S::Error;
    fn momentum(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, S::Error> {
        Ok(momentum_of(self.metric, q, v)?)
    }
    fn velocity(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, S::Error> {
        Ok(velocity_of(self.metric, q, p)?)
    }
    fn phase_velocity(
        &self,
        t: f64,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), S::Error> {
        let lc = LeviCivita::at(self.metric, q)?;
        let v = lc.sharp(p);
        let a = self.system.acceleration(t, q, &v)?;
        let mut dvg = nalgebra::SMatrix::<f64, N, N>::zeros();
        for (l, dgl) in lc.partials().iter().enumerate() {
            dvg += dgl * v[l];
        }
        Ok((v, dvg * v + lc.metric() * a))
    }
    fn energy(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> Result<f64, S::Error> {
        Ok(kinetic_of(self.metric, q, p)?)
    }
}
