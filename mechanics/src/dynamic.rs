//! Run-time-sized dynamics of a chain, for callers that learn the number of degrees of freedom
//! only at run time (the command line, a URDF chosen by the user).
//!
//! [`DynamicLagrangian`] is a thin wrapper that runs the kernels of [`crate::Lagrangian`] on a
//! vector workspace ([`crate::workspace::Heap`], Pinocchio's Model/Data split) and takes slices
//! and `nalgebra` dynamic matrices: the one composite-rigid-body mass matrix and Newton-Euler
//! bias kernel of [`Chain::mass_matrix_in`] and [`Chain::dynamics_in`] (planar for a planar
//! chain, exactly as at a fixed size), the forward dynamics is the articulated-body
//! algorithm ([`crate::aba`]), the partial derivatives of the mass matrix come from the
//! analytic kernel of the fixed-size path ([`crate::derivatives::mass_matrix_partials_into`]) on
//! a vector workspace, and the Christoffel symbols of the first kind straight from the same
//! spatial quantities without storing the `n³` partials
//! ([`crate::derivatives::christoffel_first_kind_packed_into`]), raised by one product with
//! `M⁻¹` ([`crate::dense::spd_inverse_times`], faer where it is faster).
//!
//! # Example
//! ```
//! use covariant_mechanics::{dynamic::DynamicLagrangian, sample_models::paper_arm, Lagrangian};
//! use nalgebra::{Vector2, Vector3};
//! let gravity = Vector3::new(0.0, -9.81, 0.0);
//! let dynamic = DynamicLagrangian::new(paper_arm(), gravity).unwrap();
//! let fixed = Lagrangian::<2>::new(paper_arm(), gravity).unwrap();
//! let (q, v, tau) = ([0.3, -0.2], [0.5, 1.0], [0.1, 0.0]);
//! let a = dynamic.forward_dynamics(&q, &v, &tau).unwrap();
//! let b = fixed.forward_dynamics(&Vector2::from(q), &Vector2::from(v), &Vector2::from(tau)).unwrap();
//! assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
//! // Christoffel symbols of the second kind: gamma.second(k, i, j) = Γᵏᵢⱼ
//! let gamma = dynamic.christoffel(&q).unwrap();
//! assert_eq!(gamma.second_matrices().len(), 2);
//! ```

use crate::chain::{Chain, LinkState};
use crate::dense::{DenseError, spd_inverse_times};
use crate::error::MechanicsError;
use crate::spatial::{Force, SpatialInertia};
use crate::workspace::Heap;
use covariant_geom::{GeomError, Real};
use nalgebra::{DMatrix, DVector, Vector3};

/// The Christoffel symbols at a point, both kinds, stored once per symmetric pair: both kinds
/// are symmetric in their last two indices (`Γₖᵢⱼ = Γₖⱼᵢ`, `Γᵏᵢⱼ = Γᵏⱼᵢ`), so each is an
/// `n × n(n+1)/2` matrix with column `p(i, j) = j (j + 1) / 2 + i` (`i ≤ j`) holding the
/// symbols of the pair over the first index ([`DynamicChristoffel::packed_second`]). That
/// column block is what the raise solves for, so the tensor is never scattered into `n`
/// matrices unless asked ([`DynamicChristoffel::second_matrices`], with the index order of
/// [`covariant_geom::Christoffel`]: `second[k][(i, j)] = Γᵏᵢⱼ`).
///
/// # Example
/// ```
/// use covariant_mechanics::{DynamicLagrangian, sample_models::paper_arm};
/// use nalgebra::Vector3;
/// let gamma = DynamicLagrangian::new(paper_arm(), Vector3::zeros()).unwrap().christoffel(&[0.3, 1.2]).unwrap();
/// assert_eq!(gamma.dim(), 2);
/// assert_eq!(gamma.second(0, 0, 1), gamma.second(0, 1, 0));
/// assert_eq!(gamma.second_matrices()[1][(0, 0)], gamma.second(1, 0, 0));
/// assert_eq!(gamma.packed_first().shape(), (2, 3));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicChristoffel {
    /// First kind, packed: `first[(k, p(i, j))] = Γₖᵢⱼ = ½ (∂ᵢ Mₖⱼ + ∂ⱼ Mₖᵢ − ∂ₖ Mᵢⱼ)`.
    first: DMatrix<f64>,
    /// Second kind, packed: `second[(k, p(i, j))] = Γᵏᵢⱼ = Σₗ (M⁻¹)ₖₗ Γₗᵢⱼ`.
    second: DMatrix<f64>,
}

/// The reusable workspace of [`DynamicLagrangian::christoffel_into`]: link states, the
/// first-kind kernel's scratch and the mass matrix, sized on first use.
#[derive(Default)]
struct ChristoffelWork {
    links: Vec<LinkState<f64>>,
    first_kind: crate::derivatives::FirstKindWork,
    m: DMatrix<f64>,
}

thread_local! {
    /// The run-time path's reusable Christoffel workspace (see
    /// [`DynamicLagrangian::christoffel_into`]).
    static CHRISTOFFEL_WORK: std::cell::RefCell<ChristoffelWork> =
        std::cell::RefCell::new(ChristoffelWork::default());
}

/// The column of the symmetric pair `(i, j)` (either order) in the packed storage.
#[inline]
fn pair(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

impl DynamicChristoffel {
    /// The zero tensor of `n` degrees of freedom (an output for
    /// [`DynamicLagrangian::christoffel_into`]).
    pub fn zeros(n: usize) -> Self {
        let cols = n * (n + 1) / 2;
        DynamicChristoffel {
            first: DMatrix::zeros(n, cols),
            second: DMatrix::zeros(n, cols),
        }
    }

    /// The number of degrees of freedom `n`.
    pub fn dim(&self) -> usize {
        self.first.nrows()
    }

    /// `Γₖᵢⱼ`, first kind. Panics if an index is `≥ n`.
    pub fn first(&self, k: usize, i: usize, j: usize) -> f64 {
        self.first[(k, pair(i, j))]
    }

    /// `Γᵏᵢⱼ`, second kind. Panics if an index is `≥ n`.
    pub fn second(&self, k: usize, i: usize, j: usize) -> f64 {
        self.second[(k, pair(i, j))]
    }

    /// The first kind, packed: `n × n(n+1)/2`, column `p(i, j) = j (j + 1) / 2 + i` (`i ≤ j`).
    pub fn packed_first(&self) -> &DMatrix<f64> {
        &self.first
    }

    /// The second kind, packed as [`DynamicChristoffel::packed_first`].
    pub fn packed_second(&self) -> &DMatrix<f64> {
        &self.second
    }

    /// The first kind as `n` symmetric matrices, `first[k][(i, j)] = Γₖᵢⱼ`.
    pub fn first_matrices(&self) -> Vec<DMatrix<f64>> {
        expand_pairs(&self.first)
    }

    /// The second kind as `n` symmetric matrices, `second[k][(i, j)] = Γᵏᵢⱼ`.
    pub fn second_matrices(&self) -> Vec<DMatrix<f64>> {
        expand_pairs(&self.second)
    }
}

/// A chain under uniform gravity with run-time-sized states: the equations of motion
/// `M(q) q'' + C(q, v) v + g(q) = τ` on slices. Every method checks that its slices have `dof`
/// finite entries.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicLagrangian {
    chain: Chain,
    /// Uniform gravity in world coordinates, m/s².
    pub gravity: Vector3<f64>,
}

impl DynamicLagrangian {
    /// The chain under uniform gravity `gravity` (use zero for none).
    ///
    /// # Errors
    /// [`MechanicsError::NonFinite`] if `gravity` is not finite.
    pub fn new(chain: Chain, gravity: Vector3<f64>) -> Result<Self, MechanicsError> {
        if !gravity.iter().all(|x| x.is_finite()) {
            return Err(MechanicsError::NonFinite { what: "gravity" });
        }
        Ok(DynamicLagrangian { chain, gravity })
    }

    /// The chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.chain.dof()
    }

    fn links<T: Real>(&self, q: &[T]) -> Vec<LinkState<T>> {
        let mut links = vec![LinkState::zero(); self.dof()];
        self.chain.forward_kinematics(q, &mut links);
        links
    }

    /// `M(q) a + C(q, v) v + dU(q)` for `gravity` by the one Newton-Euler kernel
    /// ([`Chain::dynamics_in`]) on a vector workspace, and `M(q)` into `m` if given.
    /// Unchecked (the callers check).
    pub(crate) fn rnea(
        &self,
        q: &[f64],
        v: &[f64],
        a: Option<&[f64]>,
        gravity: &Vector3<f64>,
        m: Option<&mut DMatrix<f64>>,
    ) -> DVector<f64> {
        let mut tau = DVector::zeros(self.dof());
        self.chain.dynamics_in::<Heap, f64>(
            q,
            v,
            a,
            gravity,
            m.map(|m| m.as_mut_slice()),
            tau.as_mut_slice(),
        );
        tau
    }

    /// The mass matrix `M(q)` (the kinetic-energy metric), by the one kernel of both sizes
    /// ([`Chain::mass_matrix_in`]).
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries.
    pub fn mass_matrix(&self, q: &[f64]) -> Result<DMatrix<f64>, MechanicsError> {
        self.chain.mass_matrix_dyn(q)
    }

    /// The mass matrix `M(q)` and the Coriolis and centrifugal torque `C(q, v) v`, from one
    /// kinematics pass of the fused kernel ([`Chain::dynamics_in`]).
    ///
    /// # Errors
    /// If `q` or `v` does not have `dof` finite entries.
    pub fn mass_matrix_and_coriolis(
        &self,
        q: &[f64],
        v: &[f64],
    ) -> Result<(DMatrix<f64>, DVector<f64>), MechanicsError> {
        self.chain.check_state("q", q)?;
        self.chain.check_state("v", v)?;
        let n = self.dof();
        let mut m = DMatrix::zeros(n, n);
        let cv = self.rnea(q, v, None, &Vector3::zeros(), Some(&mut m));
        Ok((m, cv))
    }

    /// The mass matrix and its partial derivatives, `partials[k] = ∂M/∂qₖ`, analytically from
    /// one kinematics pass: the kernel of the fixed-size path
    /// ([`crate::derivatives::mass_matrix_partials_into`]) on a vector workspace.
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries.
    pub fn mass_matrix_partials(
        &self,
        q: &[f64],
    ) -> Result<(DMatrix<f64>, Vec<DMatrix<f64>>), MechanicsError> {
        self.chain.check_state("q", q)?;
        let n = self.dof();
        let links = self.links(q);
        let mut composite = vec![SpatialInertia::zero(); n];
        let mut forces = vec![Force::zero(); n];
        let mut m = DMatrix::zeros(n, n);
        let mut partials: Vec<DMatrix<f64>> = (0..n).map(|_| DMatrix::zeros(n, n)).collect();
        crate::derivatives::mass_matrix_partials_into(
            &self.chain,
            &links,
            &mut composite,
            &mut forces,
            &mut m,
            &mut partials,
        );
        Ok((m, partials))
    }

    /// The Christoffel symbols of both kinds at `q`: [`DynamicLagrangian::christoffel_into`]
    /// into a new [`DynamicChristoffel`].
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries or `M(q)` is not positive definite.
    pub fn christoffel(&self, q: &[f64]) -> Result<DynamicChristoffel, MechanicsError> {
        let mut out = DynamicChristoffel::zeros(self.dof());
        self.christoffel_into(q, &mut out)?;
        Ok(out)
    }

    /// The Christoffel symbols of both kinds at `q` into `out` (resized to `dof` if it has
    /// another size; no allocation when it already has this one): the first kind
    /// `Γₗᵢⱼ = ½ (∂ᵢ Mₗⱼ + ∂ⱼ Mₗᵢ − ∂ₗ Mᵢⱼ)` straight from one kinematics pass, without forming
    /// the `n³` partials `∂ₖM` ([`crate::derivatives::christoffel_first_kind_packed_into`]),
    /// into the right-hand-side block that the raise reads, one column per symmetric pair
    /// `i ≤ j` (`Γᵏᵢⱼ = Γᵏⱼᵢ`, so `n(n+1)/2` columns instead of `n²`), then the second kind
    /// `X = M⁻¹ [Γₗᵢⱼ]` for all columns at once ([`crate::dense::spd_inverse_times`]: one
    /// factorization, the inverse and one matrix product; faer from `n = 6`, measured). The
    /// link states and the kernel's scratch live in a reusable thread-local workspace.
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries or `M(q)` is not positive definite (then `out`
    /// holds the first kind and an unspecified second kind).
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{dynamic::DynamicChristoffel, sample_models::paper_arm, DynamicLagrangian};
    /// use nalgebra::Vector3;
    /// let arm = DynamicLagrangian::new(paper_arm(), Vector3::zeros()).unwrap();
    /// let mut gamma = DynamicChristoffel::zeros(2);
    /// for q in [[0.3, 1.2], [-0.4, 0.7]] {
    ///     arm.christoffel_into(&q, &mut gamma).unwrap();
    ///     assert_eq!(gamma, arm.christoffel(&q).unwrap());
    /// }
    /// assert!(arm.christoffel_into(&[f64::NAN, 0.0], &mut gamma).is_err());
    /// ```
    pub fn christoffel_into(
        &self,
        q: &[f64],
        out: &mut DynamicChristoffel,
    ) -> Result<(), MechanicsError> {
        self.chain.check_state("q", q)?;
        let n = self.dof();
        if out.dim() != n {
            *out = DynamicChristoffel::zeros(n);
        }
        CHRISTOFFEL_WORK.with_borrow_mut(|work| {
            work.links.resize(n, LinkState::zero());
            self.chain.forward_kinematics(q, &mut work.links);
            if work.m.shape() != (n, n) {
                work.m = DMatrix::zeros(n, n);
            }
            crate::derivatives::christoffel_first_kind_packed_into(
                &self.chain,
                &work.links,
                &mut work.first_kind,
                &mut work.m,
                out.first.as_mut_slice(),
            );
            spd_inverse_times(&work.m, &out.first, &mut out.second).map_err(|e| match e {
                DenseError::NotPositiveDefinite { pivot } => GeomError::NotPositiveDefinite {
                    q: q.to_vec(),
                    pivot: Some(pivot),
                }
                .into(),
                DenseError::Shape { .. } => unreachable!("M is n × n and the block has n rows"),
            })
        })
    }

    /// The generalized gravity `g(q) = dU(q)`: the joint torque that holds the chain still.
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries.
    pub fn gravity_torque(&self, q: &[f64]) -> Result<DVector<f64>, MechanicsError> {
        self.chain.check_state("q", q)?;
        let zero = vec![0.0; self.dof()];
        Ok(self.rnea(q, &zero, None, &self.gravity, None))
    }

    /// The Coriolis and centrifugal torque `C(q, v) v`.
    ///
    /// # Errors
    /// If `q` or `v` does not have `dof` finite entries.
    pub fn coriolis_torque(&self, q: &[f64], v: &[f64]) -> Result<DVector<f64>, MechanicsError> {
        self.chain.check_state("q", q)?;
        self.chain.check_state("v", v)?;
        Ok(self.rnea(q, v, None, &Vector3::zeros(), None))
    }

    /// Inverse dynamics `τ = M(q) a + C(q, v) v + g(q)` by recursive Newton-Euler.
    ///
    /// # Errors
    /// If `q`, `v` or `a` does not have `dof` finite entries.
    pub fn inverse_dynamics(
        &self,
        q: &[f64],
        v: &[f64],
        a: &[f64],
    ) -> Result<DVector<f64>, MechanicsError> {
        self.chain.check_state("q", q)?;
        self.chain.check_state("v", v)?;
        self.chain.check_state("a", a)?;
        Ok(self.rnea(q, v, Some(a), &self.gravity, None))
    }

    /// Forward dynamics `q'' = M(q)⁻¹ (τ − C(q, v) v − g(q))` by the articulated-body algorithm
    /// ([`Chain::forward_dynamics_aba`]), which on this path is faster than the
    /// composite-rigid-body solve at every size measured, n = 2 to 200 (`BENCHMARKS.md`,
    /// "Long chains (mechanics)"), so there is no size below which the solve is chosen.
    ///
    /// # Errors
    /// If `q`, `v` or `tau` does not have `dof` finite entries; a geometric error if the mass
    /// matrix is not positive definite.
    pub fn forward_dynamics(
        &self,
        q: &[f64],
        v: &[f64],
        tau: &[f64],
    ) -> Result<DVector<f64>, MechanicsError> {
        self.chain.forward_dynamics_aba(q, v, tau, &self.gravity)
    }

    /// The potential energy of gravity `U(q) = −Σₖ mₖ gravity · cₖ(q)` (zero with every centre
    /// of mass at the base origin).
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries.
    pub fn potential(&self, q: &[f64]) -> Result<f64, MechanicsError> {
        self.chain.check_state("q", q)?;
        Ok(self.chain.gravity_potential(&self.links(q), &self.gravity))
    }

    /// The kinetic energy `½ vᵀ M(q) v`.
    ///
    /// # Errors
    /// If `q` or `v` does not have `dof` finite entries.
    pub fn kinetic_energy(&self, q: &[f64], v: &[f64]) -> Result<f64, MechanicsError> {
        self.chain.check_state("v", v)?;
        let m = self.mass_matrix(q)?;
        let v = DVector::from_column_slice(v);
        Ok(0.5 * (&m * &v).dot(&v))
    }

    /// The world position of the point with coordinates `offset` in the frame of chain link
    /// `link`.
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries; [`MechanicsError::LinkIndexOutOfRange`] if
    /// `link >= dof`.
    pub fn point_position(
        &self,
        q: &[f64],
        link: usize,
        offset: &Vector3<f64>,
    ) -> Result<Vector3<f64>, MechanicsError> {
        self.check_link(q, link)?;
        Ok(self.chain.point_position(&self.links(q), link, offset))
    }

    /// The world position and the `3 × dof` translational Jacobian (world axes) of the point
    /// with coordinates `offset` in the frame of chain link `link`.
    ///
    /// # Errors
    /// As [`DynamicLagrangian::point_position`].
    pub fn point_jacobian(
        &self,
        q: &[f64],
        link: usize,
        offset: &Vector3<f64>,
    ) -> Result<(Vector3<f64>, DMatrix<f64>), MechanicsError> {
        self.check_link(q, link)?;
        let n = self.dof();
        let links = self.links(q);
        let mut jac = vec![0.0; 3 * n];
        self.chain.point_jacobian(&links, link, offset, &mut jac);
        Ok((
            self.chain.point_position(&links, link, offset),
            DMatrix::from_row_slice(3, n, &jac),
        ))
    }

    fn check_link(&self, q: &[f64], link: usize) -> Result<(), MechanicsError> {
        self.chain.check_state("q", q)?;
        if link >= self.dof() {
            return Err(MechanicsError::LinkIndexOutOfRange {
                index: link,
                links: self.dof(),
            });
        }
        Ok(())
    }
}

/// The `n` symmetric matrices `out[k][(i, j)] = out[k][(j, i)] = x[(k, p(i, j))]` of a block
/// `x` (`n × n(n+1)/2`, column-major) with one column per pair `i ≤ j`,
/// `p(i, j) = j (j + 1) / 2 + i`.
fn expand_pairs(x: &DMatrix<f64>) -> Vec<DMatrix<f64>> {
    let (n, x) = (x.nrows(), x.as_slice());
    (0..n)
        .map(|k| {
            let mut out = DMatrix::<f64>::zeros(n, n);
            let o = out.as_mut_slice();
            for j in 0..n {
                let base = j * (j + 1) / 2;
                for i in 0..=j {
                    let v = x[(base + i) * n + k];
                    o[i + n * j] = v;
                    o[j + n * i] = v;
                }
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dense::failing_pivot;

    #[test]
    fn failing_pivot_finds_the_first_bad_pivot() {
        assert_eq!(
            failing_pivot(&DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 2.0])),
            None
        );
        assert_eq!(
            failing_pivot(&DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0])),
            Some(1)
        );
        assert_eq!(
            failing_pivot(&DMatrix::from_row_slice(1, 1, &[-1.0])),
            Some(0)
        );
    }
}
