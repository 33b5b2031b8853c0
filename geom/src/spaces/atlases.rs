//! Atlases of two charts with one transition map, and the built-in atlases of the sphere S².

use crate::atlas::{Atlas, bad_chart};
use crate::chart::{Chart, SmoothMap, Transition};
use crate::connection::LeviCivita;
use crate::error::GeomError;
use crate::log::{LogOptions, shooting_log};
use crate::metric::Metric;
use crate::scalar::Real;
use crate::spaces::{SphereSpherical, SphereStereographic};
use nalgebra::{SVector, Vector2};

/// A manifold covered by two charts whose metrics have the same form `M` (as the two
/// stereographic charts of a sphere do, or spherical coordinates about two axes), with the
/// transition `F` from chart 0 to chart 1 (its inverse goes back).
///
/// Each chart rates a point by `quality(metric, q)`; below `threshold` the integrators switch
/// to the other chart.
///
/// # Example
/// ```
/// use covariant_geom::Atlas;
/// use covariant_geom::spaces::TwoChartAtlas;
/// use nalgebra::Vector2;
/// let s2 = TwoChartAtlas::sphere_stereographic(1.0);
/// // The point (0.1, 0) of the north chart is near the south pole, (10, 0) in the south chart.
/// let (p, w) = s2.transition(0, 1, &Vector2::new(0.1, 0.0), &Vector2::new(0.0, 1.0)).unwrap();
/// assert!((p - Vector2::new(10.0, 0.0)).norm() < 1e-12);
/// assert!((w - Vector2::new(0.0, 100.0)).norm() < 1e-10); // Dφ = r²/|p|² on the tangential part
/// assert_eq!(s2.choose(0, &Vector2::new(10.0, 0.0)).unwrap(), 1);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct TwoChartAtlas<M, F, const N: usize> {
    /// The names of the two charts.
    pub names: [&'static str; 2],
    /// The metric, the same form in both charts.
    pub metric: M,
    /// The transition from chart 0 to chart 1.
    pub transition: F,
    /// How well a chart serves a point (in that chart); larger is better.
    pub quality: fn(&M, &SVector<f64, N>) -> f64,
    /// The quality below which a chart is left.
    pub threshold: f64,
}

impl<M, F, const N: usize> TwoChartAtlas<M, F, N> {
    fn check_chart(&self, chart: usize) -> Result<(), GeomError> {
        if chart < 2 {
            Ok(())
        } else {
            Err(bad_chart(chart, 2))
        }
    }
}

impl<M: Metric<N>, F: Transition<N>, const N: usize> Atlas<N> for TwoChartAtlas<M, F, N> {
    fn charts(&self) -> usize {
        2
    }

    fn chart_name(&self, chart: usize) -> &'static str {
        self.names.get(chart).copied().unwrap_or("no such chart")
    }

    fn check_domain(&self, chart: usize, q: &SVector<f64, N>) -> Result<(), GeomError> {
        self.check_chart(chart)?;
        self.metric.check_domain(q)
    }

    fn quality(&self, _chart: usize, q: &SVector<f64, N>) -> f64 {
        (self.quality)(&self.metric, q)
    }

    fn threshold(&self) -> f64 {
        self.threshold
    }

    fn transition(
        &self,
        from: usize,
        to: usize,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SVector<f64, N>, SVector<f64, N>), GeomError> {
        self.check_chart(from)?;
        self.check_chart(to)?;
        self.metric.check_domain(q)?;
        let (p, w) = match (from, to) {
            (0, 1) => self.transition.push_forward(q, v),
            (1, 0) => (
                self.transition.inverse(q),
                self.transition.pull_vector(q, v),
            ),
            _ => (*q, *v),
        };
        if !(p.iter().chain(w.iter()).all(|x| x.is_finite())) {
            return Err(GeomError::NonFinite {
                what: "chart transition",
                q: q.iter().copied().collect(),
            });
        }
        self.metric.check_domain(&p)?;
        Ok((p, w))
    }

    fn connection(&self, chart: usize, q: &SVector<f64, N>) -> Result<LeviCivita<N>, GeomError> {
        self.check_chart(chart)?;
        LeviCivita::at(&self.metric, q)
    }
}

impl<M: Metric<N> + Chart<N>, F: Transition<N>, const N: usize> TwoChartAtlas<M, F, N> {
    /// The logarithm on the atlas by shooting: `q` in chart `chart_q`, `p` in chart `chart_p`;
    /// returns `(c, q_c, v)`, the chart `c` the geodesic was found in, `q` there and the
    /// initial velocity `v` there, with `exp_{q_c}(v)` the point `p`
    /// ([`crate::atlas::exp_on_atlas`] from `(c, q_c, v)` reaches it).
    ///
    /// Both points are carried into each chart; the charts are tried in the order of how well
    /// they serve the pair (the smaller of the two points' [`Atlas::quality`]), and in each the
    /// globalized shooting solver ([`shooting_log`]) aims at the representative of `p` the short
    /// way round from `q` (`q_c + difference(p_c, q_c)`). The first chart whose solve succeeds
    /// answers. A geodesic that leaves a chart is found in the other one: on the sphere, the
    /// minimizing arc between two points misses the poles of at least one of the two spherical
    /// charts unless it runs through a pole of each.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::{Metric, log::LogOptions, spaces::TwoChartAtlas};
    /// use nalgebra::Vector2;
    /// let s2 = TwoChartAtlas::sphere_spherical(1.0);
    /// // across the north pole: (θ, φ) = (0.3, 0) to (0.3, π) are 0.6 apart
    /// let (q, p) = (Vector2::new(0.3, 0.0), Vector2::new(0.3, std::f64::consts::PI));
    /// let (c, qc, v) = s2.shooting_log(0, &q, 0, &p, &LogOptions::default()).unwrap();
    /// assert_eq!(c, 1); // in the chart about the x axis, where the arc is off the poles
    /// assert!((s2.metric.norm(&qc, &v) - 0.6).abs() < 1e-10);
    /// ```
    ///
    /// # Errors
    /// A chart index out of range or a point outside its chart; otherwise, if no chart's solve
    /// succeeds, the error of the best-rated chart (see [`shooting_log`]).
    #[allow(clippy::type_complexity)]
    pub fn shooting_log(
        &self,
        chart_q: usize,
        q: &SVector<f64, N>,
        chart_p: usize,
        p: &SVector<f64, N>,
        options: &LogOptions,
    ) -> Result<(usize, SVector<f64, N>, SVector<f64, N>), GeomError> {
        self.check_chart(chart_q)?;
        self.check_chart(chart_p)?;
        self.metric.check_domain(q)?;
        self.metric.check_domain(p)?;
        let zero = SVector::<f64, N>::zeros();
        let mut candidates = [None, None];
        for (c, slot) in candidates.iter_mut().enumerate() {
            let qc = self.transition(chart_q, c, q, &zero).map(|x| x.0);
            let pc = self.transition(chart_p, c, p, &zero).map(|x| x.0);
            if let (Ok(qc), Ok(pc)) = (qc, pc) {
                let rating = self.quality(c, &qc).min(self.quality(c, &pc));
                *slot = Some((rating, c, qc, pc));
            }
        }
        let mut order: [_; 2] = candidates;
        if let [Some(a), Some(b)] = &order
            && b.0 > a.0
        {
            order.swap(0, 1);
        }
        let mut first_error = None;
        for (_, c, qc, pc) in order.into_iter().flatten() {
            let target = qc + self.metric.difference(&pc, &qc);
            match shooting_log(&self.metric, &qc, &target, options) {
                Ok(v) => return Ok((c, qc, v)),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        Err(first_error.unwrap_or_else(|| GeomError::InvalidArgument {
            name: "p",
            reason: "no chart of the atlas holds both points".into(),
        }))
    }
}

/// The transition between the two stereographic charts of the sphere of radius `r` (from the
/// north pole and from the south pole): the inversion `p ↦ r² p / |p|²`, its own inverse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereographicInversion {
    /// The radius `r > 0`.
    pub radius: f64,
}

impl SmoothMap<2, 2> for StereographicInversion {
    fn eval<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        let s = (p[0] * p[0] + p[1] * p[1]).recip() * (self.radius * self.radius);
        Vector2::new(p[0] * s, p[1] * s)
    }
}

impl Transition<2> for StereographicInversion {
    fn inverse<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        self.eval(p)
    }
}

/// `atan2(y, x)` with a derivative that is finite wherever `(x, y) ≠ 0`.
///
/// num-dual's `atan2` differentiates `atan(y / x)`, which is not finite at `x = 0`; this
/// differentiates `atan(y / x)` or `−atan(x / y)`, whichever quotient is at most 1 in size, and
/// adds the constant that makes the value `atan2(y, x)`.
fn atan2<T: Real>(y: T, x: T) -> T {
    let (yr, xr) = (y.re(), x.re());
    let value = yr.atan2(xr);
    if xr.abs() >= yr.abs() {
        (y / x).atan() + T::from(value - (yr / xr).atan())
    } else {
        -(x / y).atan() + T::from(value + (xr / yr).atan())
    }
}

/// The transition from spherical coordinates `(θ, φ)` about the z axis,
/// `(sin θ cos φ, sin θ sin φ, cos θ)`, to spherical coordinates `(θ', φ')` about the x axis,
/// `(cos θ', sin θ' cos φ', sin θ' sin φ')`, on a sphere of any radius.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SphericalAxisChange;

impl SmoothMap<2, 2> for SphericalAxisChange {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
        let (st, ct) = q[0].sin_cos();
        let (sp, cp) = q[1].sin_cos();
        let (x, y, z) = (st * cp, st * sp, ct);
        Vector2::new(atan2((y * y + z * z).sqrt(), x), atan2(z, y))
    }
}

impl Transition<2> for SphericalAxisChange {
    fn inverse<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        let (st, ct) = p[0].sin_cos();
        let (sp, cp) = p[1].sin_cos();
        let (x, y, z) = (ct, st * cp, st * sp);
        Vector2::new(atan2((x * x + y * y).sqrt(), z), atan2(y, x))
    }
}

/// The sphere in two spherical charts: chart 0 about the z axis, chart 1 about the x axis.
pub type SphereSphericalAtlas = TwoChartAtlas<SphereSpherical, SphericalAxisChange, 2>;

/// The sphere in its two stereographic charts: chart 0 from the north pole, chart 1 from the
/// south pole.
pub type SphereStereographicAtlas = TwoChartAtlas<SphereStereographic, StereographicInversion, 2>;

impl SphereSphericalAtlas {
    /// The sphere of radius `radius` in spherical coordinates about the z axis (chart 0) and
    /// about the x axis (chart 1). A chart rates a point by `sin θ` (1 on its equator, 0 at its
    /// poles) and is left below `sin θ = 1/2`; the other chart then rates the point above
    /// `√3/2`.
    pub fn sphere_spherical(radius: f64) -> Self {
        TwoChartAtlas {
            names: ["spherical (z axis)", "spherical (x axis)"],
            metric: SphereSpherical::new(radius),
            transition: SphericalAxisChange,
            quality: |_, q| q[0].sin(),
            threshold: 0.5,
        }
    }
}

impl SphereStereographicAtlas {
    /// The sphere of radius `r` in stereographic coordinates from the north pole (chart 0) and
    /// from the south pole (chart 1). A chart rates a point by `r² / (r² + |p|²)` (1 at the
    /// centre, ½ on the equator, 0 at the centre of projection) and is left below 1/5 (at
    /// `|p| = 2r`), where the other chart rates it 4/5.
    pub fn sphere_stereographic(radius: f64) -> Self {
        TwoChartAtlas {
            names: ["stereographic (north)", "stereographic (south)"],
            metric: SphereStereographic::new(radius),
            transition: StereographicInversion { radius },
            quality: |m, p| {
                let r2 = m.radius * m.radius;
                r2 / (r2 + p.norm_squared())
            },
            threshold: 0.2,
        }
    }
}
