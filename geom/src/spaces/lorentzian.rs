//! Lorentzian built-ins (signature `(−, +, …, +)`, units with `G = c = 1`): Minkowski space,
//! the Schwarzschild black hole in Schwarzschild and in ingoing Eddington-Finkelstein
//! coordinates with the chart change between them, and de Sitter space in flat slicing.

use crate::chart::{Chart, Coordinate, SmoothMap, Transition};
use crate::connection::{ConstantSpeed, Geodesic};
use crate::error::GeomError;
use crate::integrate::{IntegrateOptions, Method, Sampler, Step, Trajectory, integrate_with};
use crate::jacobi::integration_error;
use crate::metric::{Metric, Signature};
use crate::scalar::Real;
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use std::f64::consts::{FRAC_PI_2, PI};

/// Minkowski space `R^{1,N−1}` in inertial coordinates `(t, x¹, …, x^{N−1})`:
/// `G = diag(−1, 1, …, 1)`, flat.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, metric::CausalCharacter, spaces::Minkowski};
/// use nalgebra::Vector4;
/// let q = Vector4::zeros();
/// let light = Vector4::new(1.0, 1.0, 0.0, 0.0);
/// assert_eq!(Minkowski::<4>.causal_character(&q, &light, 1e-12), CausalCharacter::Null);
/// assert_eq!(Minkowski::<4>.inner(&q, &Vector4::x(), &Vector4::x()), -1.0);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Minkowski<const N: usize>;

impl<const N: usize> Chart<N> for Minkowski<N> {
    fn name(&self) -> &'static str {
        "Minkowski"
    }
    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Line; N]
    }
}

impl<const N: usize> Metric<N> for Minkowski<N> {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    fn matrix<T: Real>(&self, _q: &SVector<T, N>) -> SMatrix<T, N, N> {
        SMatrix::from_fn(|i, j| match (i, j) {
            (0, 0) => -T::one(),
            _ if i == j => T::one(),
            _ => T::zero(),
        })
    }
}

/// The Schwarzschild metric of mass `M` in Schwarzschild coordinates `(t, r, θ, φ)`, outside
/// the horizon (`r > 2M`):
///
/// ```text
/// ds² = −(1 − 2M/r) dt² + dr² / (1 − 2M/r) + r² (dθ² + sin²θ dφ²).
/// ```
///
/// # Example
/// ```
/// use covariant_geom::{Curvature, spaces::Schwarzschild};
/// use nalgebra::Vector4;
/// let k = Curvature::at(&Schwarzschild::new(1.0), &Vector4::new(0.0, 6.0, 1.0, 0.0)).unwrap();
/// assert!((k.kretschmann() - 48.0 / 6f64.powi(6)).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schwarzschild {
    /// The mass `M > 0` (geometric units: the horizon is at `r = 2M`).
    pub mass: f64,
}

impl Schwarzschild {
    /// The black hole of mass `mass`.
    pub fn new(mass: f64) -> Self {
        Schwarzschild { mass }
    }

    /// The conserved energy `E = (1 − 2M/r) ṫ` and angular momentum `L = r² sin²θ φ̇` of a
    /// geodesic with velocity `v` at `q` (per unit mass for a timelike geodesic in proper
    /// time): the Killing vectors `∂_t` and `∂_φ` contracted with the velocity, `E = −g(∂_t, v)`,
    /// `L = g(∂_φ, v)`.
    pub fn energy_angular_momentum(&self, q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> (f64, f64) {
        let f = 1.0 - 2.0 * self.mass / q[1];
        let s = q[2].sin();
        (f * v[0], q[1] * q[1] * s * s * v[3])
    }

    /// A light ray in the equatorial plane (`θ = π/2`) of impact parameter `b = L / E`, sent
    /// in from radius `r0` (at `φ = 0`) and followed over the affine parameter
    /// `2 √(r0² − b²)` (out to about `r0` again), as a null geodesic kept null by projection
    /// (`E = 1`, `L = b`: `ṫ = 1/f`, `φ̇ = b/r²`, `ṙ = −√(1 − f b²/r²)`, `f = 1 − 2M/r`), by DOP853
    /// at relative tolerance `rtol`, sampled every `sample_dt` of affine parameter (every step
    /// if `None`).
    ///
    /// The deflection is the angle by which the direction of motion turns between the ray's
    /// ends, in the Cartesian components of the plane, unwrapped (above π for a ray that winds
    /// around the photon sphere): far from the mass (`r0 ≫ b`) it tends to the bending angle
    /// `4M/b + 15π M²/(4b²) + …` (Keeton & Petters 2005), `4M/b` in the weak field.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::Schwarzschild;
    /// let ray = Schwarzschild::new(1.0).light_ray(1000.0, 1e6, 1e-12, None).unwrap();
    /// assert!((ray.deflection / (4.0 / 1000.0) - 1.0).abs() < 3e-3); // 4M/b to O(M/b)
    /// ```
    ///
    /// # Errors
    /// [`GeomError::InvalidArgument`] unless `b > 3√3 M` (below it the ray is captured),
    /// `r0 > b` and `rtol > 0`, all finite; an error of the integration otherwise.
    pub fn light_ray(
        &self,
        b: f64,
        r0: f64,
        rtol: f64,
        sample_dt: Option<f64>,
    ) -> Result<LightRay, GeomError> {
        let m = self.mass;
        let capture = 27f64.sqrt() * m;
        if !(m.is_finite() && m > 0.0) {
            return Err(invalid("mass", format!("must be positive, got {m}")));
        }
        if !(b.is_finite() && b > capture) {
            return Err(invalid(
                "b",
                format!("the impact parameter must exceed 3√3 M = {capture} (capture), got {b}"),
            ));
        }
        if !(r0.is_finite() && r0 > b) {
            return Err(invalid("r0", format!("must exceed b = {b}, got {r0}")));
        }
        check_rtol(rtol)?;
        let f = 1.0 - 2.0 * m / r0;
        let q0 = Vector4::new(0.0, r0, FRAC_PI_2, 0.0);
        let v0 = Vector4::new(
            1.0 / f,
            -(1.0 - f * b * b / (r0 * r0)).sqrt(),
            0.0,
            b / (r0 * r0),
        );
        let trajectory = equatorial(
            self,
            &q0,
            &v0,
            0.0,
            2.0 * (r0 * r0 - b * b).sqrt(),
            rtol,
            sample_dt,
            &mut |_| {},
        )?;
        let (_, q1, v1) = trajectory.last();
        Ok(LightRay {
            deflection: heading(&q1, &v1) - heading(&q0, &v0),
            trajectory,
        })
    }

    /// A bound timelike orbit in the equatorial plane of semi-latus rectum `p` and eccentricity
    /// `e` (`r = p / (1 + e cos χ)`, so `a (1 − e²) = p`), started at its apoapsis
    /// `r = p / (1 − e)`, `φ = 0`, with `L² = p² M / (p − 3M − e² M)` and
    /// `E² = (p − 2M − 2eM)(p − 2M + 2eM) / (p (p − 3M − e² M))` (geometric units with `p` in
    /// units of `M`), followed for `radial_periods` Newtonian radial periods `2π a^{3/2}` of
    /// proper time as a geodesic kept at `g(u, u) = −1` by projection, by DOP853 at `rtol`,
    /// sampled every `sample_dt` of proper time (every step if `None`).
    ///
    /// The periapses are located on each step's dense output (the sign change of `ṙ`, by
    /// bisection to round-off), and their successive angles give the periapsis advance per
    /// orbit, which [`Schwarzschild::periapsis_advance`] gives in closed form (to first order
    /// `6π M / p = 6π M / (a (1 − e²))`).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::Schwarzschild;
    /// let bh = Schwarzschild::new(1.0);
    /// let orbit = bh.bound_orbit(20.0, 0.5, 3.5, 1e-12, None).unwrap();
    /// assert_eq!(orbit.periapses.len(), 3);
    /// assert!((orbit.advance - bh.periapsis_advance(20.0, 0.5)).abs() < 1e-8);
    /// ```
    ///
    /// # Errors
    /// [`GeomError::InvalidArgument`] unless `0 ≤ e < 1`, `p > (6 + 2e) M` (a stable bound
    /// orbit), `radial_periods > 0` and `rtol > 0`, all finite; an error of the integration
    /// otherwise.
    pub fn bound_orbit(
        &self,
        p: f64,
        e: f64,
        radial_periods: f64,
        rtol: f64,
        sample_dt: Option<f64>,
    ) -> Result<BoundOrbit, GeomError> {
        let m = self.mass;
        if !(m.is_finite() && m > 0.0) {
            return Err(invalid("mass", format!("must be positive, got {m}")));
        }
        if !(e.is_finite() && (0.0..1.0).contains(&e)) {
            return Err(invalid("e", format!("must be in [0, 1), got {e}")));
        }
        if !(p.is_finite() && p > (6.0 + 2.0 * e) * m) {
            return Err(invalid(
                "p",
                format!(
                    "a stable bound orbit needs p > (6 + 2e) M = {}, got {p}",
                    (6.0 + 2.0 * e) * m
                ),
            ));
        }
        if !(radial_periods.is_finite() && radial_periods > 0.0) {
            return Err(invalid(
                "radial_periods",
                format!("must be positive, got {radial_periods}"),
            ));
        }
        check_rtol(rtol)?;
        // in units of M
        let (pm, ra) = (p / m, p / (1.0 - e));
        let denominator = pm - 3.0 - e * e;
        let l = m * (pm * pm / denominator).sqrt();
        let energy = ((pm - 2.0 - 2.0 * e) * (pm - 2.0 + 2.0 * e) / (pm * denominator)).sqrt();
        let q0 = Vector4::new(0.0, ra, FRAC_PI_2, 0.0);
        let v0 = Vector4::new(energy / (1.0 - 2.0 * m / ra), 0.0, 0.0, l / (ra * ra));
        let period = 2.0 * PI * (p / (1.0 - e * e)).powf(1.5) / m.sqrt();
        let mut periapses = Vec::new();
        let trajectory = equatorial(
            self,
            &q0,
            &v0,
            -1.0,
            radial_periods * period,
            rtol,
            sample_dt,
            &mut |s| {
                if s.v0[1] < 0.0 && s.v1[1] >= 0.0 {
                    // the periapsis inside this step: ṙ = 0 by bisection on the dense output
                    let (mut lo, mut hi) = (s.t0, s.t1);
                    for _ in 0..80 {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if s.interpolate(mid).1[1] < 0.0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    periapses.push(s.interpolate(0.5 * (lo + hi)).0[3]);
                }
            },
        )?;
        let advance = match periapses.len() {
            0 | 1 => f64::NAN,
            n => (periapses[n - 1] - periapses[0]) / (n - 1) as f64 - 2.0 * PI,
        };
        Ok(BoundOrbit {
            periapses,
            advance,
            trajectory,
        })
    }

    /// The exact periapsis advance per radial period of a bound equatorial orbit of semi-latus
    /// rectum `p` and eccentricity `e`:
    /// `Δφ = 2 ∫₀^π √(p / (p − 6M − 2eM cos χ)) dχ − 2π` (Cutler, Kennefick & Poisson 1994),
    /// by the trapezoidal rule on 512 intervals of the smooth even periodic integrand (which
    /// converges geometrically); to first order in `M/p` it is `6π M / p`. `NaN` outside
    /// `0 ≤ e < 1`, `p > (6 + 2e) M`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::Schwarzschild;
    /// let d = Schwarzschild::new(1.0).periapsis_advance(1000.0, 0.2);
    /// let first = 6.0 * std::f64::consts::PI / 1000.0;
    /// assert!((d / first - 1.0).abs() < 1e-2);
    /// ```
    pub fn periapsis_advance(&self, p: f64, e: f64) -> f64 {
        let m = self.mass;
        if !((0.0..1.0).contains(&e) && p > (6.0 + 2.0 * e) * m && m > 0.0) {
            return f64::NAN;
        }
        let n = 512;
        let h = PI / n as f64;
        let g = |x: f64| (p / (p - 6.0 * m - 2.0 * e * m * x.cos())).sqrt();
        let mut s = 0.5 * (g(0.0) + g(PI));
        for k in 1..n {
            s += g(k as f64 * h);
        }
        2.0 * s * h - 2.0 * PI
    }
}

/// A light ray of [`Schwarzschild::light_ray`].
#[derive(Clone, Debug)]
pub struct LightRay {
    /// The angle the direction of motion turns by between the ends, in radians, unwrapped.
    pub deflection: f64,
    /// The null geodesic `(t, r, θ, φ)` against the affine parameter.
    pub trajectory: Trajectory<SVector<f64, 4>>,
}

/// A bound orbit of [`Schwarzschild::bound_orbit`].
#[derive(Clone, Debug)]
pub struct BoundOrbit {
    /// The angle `φ` of each periapsis passed, in order (unwrapped: it grows by `2π` and the
    /// advance each orbit).
    pub periapses: Vec<f64>,
    /// The mean periapsis advance per radial period, `(φₙ − φ₁)/(n − 1) − 2π`; `NaN` with fewer
    /// than two periapses.
    pub advance: f64,
    /// The geodesic `(t, r, θ, φ)` against proper time.
    pub trajectory: Trajectory<SVector<f64, 4>>,
}

fn invalid(name: &'static str, reason: String) -> GeomError {
    GeomError::InvalidArgument { name, reason }
}

fn check_rtol(rtol: f64) -> Result<(), GeomError> {
    if rtol.is_finite() && rtol > 0.0 {
        Ok(())
    } else {
        Err(invalid("rtol", format!("must be positive, got {rtol}")))
    }
}

/// The angle of the direction of motion in the equatorial plane, `(ṙ, r φ̇)` turned by `φ`
/// (the Cartesian components of the plane), continuous along a ray with `φ̇ > 0`: `φ` plus the
/// angle of `(ṙ, r φ̇)`, which stays in `(0, π)`.
fn heading(q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> f64 {
    q[3] + (q[1] * v[3]).atan2(v[1])
}

/// A geodesic of `bh` from `(q0, v0)` over `[0, t1]` kept at `g(u, u) = speed` by projection,
/// by DOP853 at `rtol`, sampled every `sample_dt`, handing each step to `observe` as well.
#[allow(clippy::too_many_arguments)]
fn equatorial(
    bh: &Schwarzschild,
    q0: &SVector<f64, 4>,
    v0: &SVector<f64, 4>,
    speed: f64,
    t1: f64,
    rtol: f64,
    sample_dt: Option<f64>,
    observe: &mut dyn FnMut(&Step<'_, SVector<f64, 4>>),
) -> Result<Trajectory<SVector<f64, 4>>, GeomError> {
    let projection = ConstantSpeed {
        metric: bh,
        value: speed,
    };
    let opts = IntegrateOptions::new(Method::dop853(rtol), t1)
        .projected_by(&projection)
        .sampling(sample_dt);
    let mut sampler = Sampler::new(&opts).map_err(|e| integration_error(e, q0))?;
    let stats = integrate_with(&Geodesic(bh), q0, v0, &opts, &mut |s| {
        observe(&s);
        sampler.record(&s, 0);
    })
    .map_err(|e| integration_error(e, q0))?;
    sampler.finish(stats).map_err(|e| integration_error(e, q0))
}

impl Chart<4> for Schwarzschild {
    fn name(&self) -> &'static str {
        "Schwarzschild"
    }
    fn coordinates(&self) -> [Coordinate; 4] {
        [
            Coordinate::Line,
            Coordinate::Interval {
                lo: 2.0 * self.mass,
                hi: f64::INFINITY,
            },
            Coordinate::Interval { lo: 0.0, hi: PI },
            Coordinate::Angle,
        ]
    }
}

impl Metric<4> for Schwarzschild {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    #[inline]
    fn matrix<T: Real>(&self, q: &SVector<T, 4>) -> SMatrix<T, 4, 4> {
        let r = q[1];
        let f = T::one() - r.recip() * (2.0 * self.mass);
        let r2 = r * r;
        let s = q[2].sin();
        Matrix4::from_diagonal(&Vector4::new(-f, f.recip(), r2, r2 * s * s))
    }
}

/// The Schwarzschild metric of mass `M` in ingoing Eddington-Finkelstein coordinates
/// `(v, r, θ, φ)`, `v = t + r + 2M ln(r/2M − 1)`, regular across the horizon (`r > 0`):
///
/// ```text
/// ds² = −(1 − 2M/r) dv² + 2 dv dr + r² (dθ² + sin²θ dφ²).
/// ```
///
/// At `r = 2M` the `(v, r)` block is `[[0, 1], [1, 0]]`: nondegenerate but with zero diagonal,
/// which the pivoted factorization ([`crate::scalar::SymFactor`]) handles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EddingtonFinkelstein {
    /// The mass `M > 0`.
    pub mass: f64,
}

impl EddingtonFinkelstein {
    /// The black hole of mass `mass`.
    pub fn new(mass: f64) -> Self {
        EddingtonFinkelstein { mass }
    }
}

impl Chart<4> for EddingtonFinkelstein {
    fn name(&self) -> &'static str {
        "ingoing Eddington-Finkelstein"
    }
    fn coordinates(&self) -> [Coordinate; 4] {
        [
            Coordinate::Line,
            Coordinate::POSITIVE,
            Coordinate::Interval { lo: 0.0, hi: PI },
            Coordinate::Angle,
        ]
    }
}

impl Metric<4> for EddingtonFinkelstein {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    fn matrix<T: Real>(&self, q: &SVector<T, 4>) -> SMatrix<T, 4, 4> {
        let r = q[1];
        let f = T::one() - r.recip() * (2.0 * self.mass);
        let r2 = r * r;
        let s = q[2].sin();
        let (z, o) = (T::zero(), T::one());
        Matrix4::new(-f, o, z, z, o, z, z, z, z, z, r2, z, z, z, z, r2 * s * s)
    }
}

/// The chart change from Schwarzschild `(t, r, θ, φ)` to ingoing Eddington-Finkelstein
/// `(v, r, θ, φ)` coordinates outside the horizon: `v = t + r*`, with the tortoise coordinate
/// `r* = r + 2M ln(r/2M − 1)`. Pulling the Eddington-Finkelstein metric back by it gives the
/// Schwarzschild metric.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, SmoothMap, Transition, metric::Pullback};
/// use covariant_geom::spaces::{EddingtonFinkelstein, Schwarzschild, SchwarzschildToEddingtonFinkelstein};
/// use nalgebra::Vector4;
/// let chart_change = SchwarzschildToEddingtonFinkelstein { mass: 1.0 };
/// let q = Vector4::new(0.5, 5.0, 1.2, 0.3);
/// let g = Pullback::new(chart_change, EddingtonFinkelstein::new(1.0)).at(&q).unwrap();
/// assert!((g - Schwarzschild::new(1.0).at(&q).unwrap()).amax() < 1e-14);
/// assert!((chart_change.inverse(&chart_change.value(&q)) - q).amax() < 1e-14);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SchwarzschildToEddingtonFinkelstein {
    /// The mass `M > 0`.
    pub mass: f64,
}

impl SchwarzschildToEddingtonFinkelstein {
    fn tortoise<T: Real>(&self, r: T) -> T {
        r + (r / (2.0 * self.mass) - 1.0).ln() * (2.0 * self.mass)
    }
}

impl SmoothMap<4, 4> for SchwarzschildToEddingtonFinkelstein {
    fn eval<T: Real>(&self, q: &SVector<T, 4>) -> SVector<T, 4> {
        Vector4::new(q[0] + self.tortoise(q[1]), q[1], q[2], q[3])
    }
}

impl Transition<4> for SchwarzschildToEddingtonFinkelstein {
    fn inverse<T: Real>(&self, p: &SVector<T, 4>) -> SVector<T, 4> {
        Vector4::new(p[0] - self.tortoise(p[1]), p[1], p[2], p[3])
    }
}

/// De Sitter space of Hubble rate `H` in flat slicing, coordinates `(t, x¹, …, x^{N−1})`:
/// `ds² = −dt² + e^{2Ht} |dx|²`. It has constant curvature: `Rᵢⱼₖₗ = H² (gᵢₖ gⱼₗ − gᵢₗ gⱼₖ)`,
/// sectional curvature `H²` on every nondegenerate plane, scalar curvature `N (N − 1) H²`.
///
/// # Example
/// ```
/// use covariant_geom::{Curvature, spaces::DeSitter};
/// use nalgebra::Vector4;
/// let k = Curvature::at(&DeSitter::<4>::new(0.5), &Vector4::new(0.3, 1.0, 2.0, 3.0)).unwrap();
/// assert!((k.scalar() - 12.0 * 0.25).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeSitter<const N: usize> {
    /// The Hubble rate `H > 0` (`H² = Λ/3` in four dimensions).
    pub hubble: f64,
}

impl<const N: usize> DeSitter<N> {
    /// De Sitter space of Hubble rate `hubble`.
    pub fn new(hubble: f64) -> Self {
        DeSitter { hubble }
    }
}

impl<const N: usize> Chart<N> for DeSitter<N> {
    fn name(&self) -> &'static str {
        "de Sitter (flat slicing)"
    }
    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Line; N]
    }
}

impl<const N: usize> Metric<N> for DeSitter<N> {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let a2 = (q[0] * (2.0 * self.hubble)).exp();
        SMatrix::from_fn(|i, j| match (i, j) {
            (0, 0) => -T::one(),
            _ if i == j => a2,
            _ => T::zero(),
        })
    }
}
