//! The kinetic-energy metric of a chain: the configuration space as a Riemannian manifold.
//!
//! The paper's metric (Section 2.C),
//!
//! ```text
//! g(v, v) = Σⱼ mⱼ |x_Gj'|² + Ωⱼᵀ I_Gj Ωⱼ,
//! ```
//!
//! is twice the kinetic energy, `g(v, v) = vᵀ M(q) v`, with `M` the mass matrix. It is assembled
//! by the composite-rigid-body algorithm, generic over the scalar, so the Levi-Civita connection,
//! geodesics and curvature of the configuration space come from `covariant-geom` unchanged.

use crate::chain::{Chain, LinkState};
use crate::error::MechanicsError;
use crate::workspace::Stack;
use covariant_geom::metric::{check_spd_factor, check_velocity};
use covariant_geom::scalar::SpdFactor;
use covariant_geom::{GeomError, Metric, Real};
use nalgebra::{SMatrix, SVector, Vector3};

/// The kinetic-energy metric `M(q)` of a chain with `N` degrees of freedom.
///
/// # Example
/// ```
/// use covariant_geom::{LeviCivita, Metric};
/// use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
/// use nalgebra::Vector2;
/// let g = KineticMetric::<2>::new(paper_arm()).unwrap();
/// let q = Vector2::new(0.3, 0.4);
/// let m = g.at(&q).unwrap();
/// assert!((m - m.transpose()).amax() == 0.0);
/// // Christoffel symbols by AD through the composite-rigid-body algorithm:
/// let gamma = LeviCivita::at(&g, &q).unwrap().christoffel();
/// assert!(gamma.second[0][(1, 1)].is_finite());
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct KineticMetric<const N: usize> {
    chain: Chain,
}

impl<const N: usize> KineticMetric<N> {
    /// The metric of `chain`, which must have `N` degrees of freedom.
    ///
    /// # Errors
    /// [`MechanicsError::Dimension`] if `chain.dof() != N`.
    pub fn new(chain: Chain) -> Result<Self, MechanicsError> {
        if chain.dof() != N {
            return Err(MechanicsError::Dimension {
                what: "chain degrees of freedom",
                expected: N,
                found: chain.dof(),
            });
        }
        Ok(KineticMetric { chain })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Forward kinematics into a stack array.
    #[inline]
    pub fn links<T: Real>(&self, q: &SVector<T, N>) -> [LinkState<T>; N] {
        let mut links = [LinkState::zero(); N];
        self.chain.forward_kinematics(q.as_slice(), &mut links);
        links
    }

    /// The factorization of `M(q)` and the Coriolis and centrifugal torque `C(q, v) v`, from one
    /// pass of the fused fixed-size kernel (the Newton-Euler recursion without gravity; planar
    /// when the chain is).
    ///
    /// # Errors
    /// If the mass matrix is not finite or not positive definite at `q`.
    #[inline]
    pub fn mass_factor_and_coriolis(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<(SpdFactor<N>, SVector<f64, N>), GeomError> {
        let mut m = SMatrix::<f64, N, N>::zeros();
        let mut cv = SVector::<f64, N>::zeros();
        self.chain.dynamics_in::<Stack<N>, f64>(
            q.as_slice(),
            v.as_slice(),
            None,
            &Vector3::zeros(),
            Some(m.as_mut_slice()),
            cv.as_mut_slice(),
        );
        Ok((check_spd_factor(&m, q)?, cv))
    }
}

impl<const N: usize> Metric<N> for KineticMetric<N> {
    #[inline]
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        // The one mass-matrix kernel (`Chain::mass_matrix_in`) on a stack workspace.
        let mut m = SMatrix::<T, N, N>::zeros();
        self.chain
            .mass_matrix_in::<Stack<N>, T>(q.as_slice(), m.as_mut_slice());
        m
    }

    /// `M(q)` and `∂ₖM(q)` analytically, from one kinematics pass
    /// ([`crate::derivatives::mass_matrix_partials`]), instead of `N` dual-number passes; the
    /// Christoffel symbols, `Γ(v, v)`, covariant derivatives and contact forces on the chain all
    /// start from it (curvature, which needs `∂²M`, still differentiates [`Metric::matrix`]).
    #[inline]
    fn partials(&self, q: &SVector<f64, N>) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
        crate::derivatives::mass_matrix_partials(&self.chain, &self.links(q))
    }

    /// `Γ(v, v) = M⁻¹ C(q, v) v`: the Newton-Euler recursion without gravity (one fused pass
    /// with the mass matrix), then an `L D Lᵀ` solve, `O(n²)` instead of the `O(n³)` jet.
    #[inline]
    fn gamma_vv(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        check_velocity(q, v)?;
        let (m, cv) = self.mass_factor_and_coriolis(q, v)?;
        Ok(m.solve(&cv))
    }
}
