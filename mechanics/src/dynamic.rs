//! Run-time-sized dynamics of a chain, for callers that learn the number of degrees of freedom
//! only at run time (the command line, a URDF chosen by the user).
//!
//! [`DynamicLagrangian`] is a thin wrapper that runs the kernels of [`crate::Lagrangian`] on a
//! vector workspace ([`crate::workspace::Heap`], Pinocchio's Model/Data split) and takes slices
//! and `nalgebra` dynamic matrices: the one composite-rigid-body mass matrix and Newton-Euler
//! bias kernel of [`Chain::mass_matrix_in`] and [`Chain::dynamics_in`] (planar for a planar
//! chain, exactly as at a fixed size), the forward dynamics is the articulated-body
//! algorithm ([`crate::aba`]), and the partial derivatives of the mass matrix (hence the
//! Christoffel symbols) come from the analytic kernel of the fixed-size path
//! ([`crate::derivatives::mass_matrix_partials_into`]) on a vector workspace, the first-kind
//! assembly is geom's ([`covariant_geom::connection::christoffel_first_kind`]) and the raise is
//! one block solve ([`crate::dense::spd_solve`], faer where it is faster).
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
//! // Christoffel symbols of the second kind: second[k][(i, j)] = Γᵏᵢⱼ
//! let gamma = dynamic.christoffel(&q).unwrap();
//! assert_eq!(gamma.second.len(), 2);
//! ```

use crate::chain::{Chain, LinkState};
use crate::dense::{DenseError, spd_solve};
use crate::error::MechanicsError;
use crate::spatial::{Force, SpatialInertia};
use crate::workspace::Heap;
use covariant_geom::{GeomError, Real};
use nalgebra::{DMatrix, DVector, Vector3};

/// The Christoffel symbols at a point, both kinds, with the same index order as
/// [`covariant_geom::Christoffel`]: `first[k][(i, j)] = Γₖᵢⱼ`, `second[k][(i, j)] = Γᵏᵢⱼ`.
#[derive(Clone, Debug, PartialEq)]
pub struct DynamicChristoffel {
    /// First kind: `first[k][(i, j)] = Γₖᵢⱼ = ½ (∂ᵢ Mₖⱼ + ∂ⱼ Mₖᵢ − ∂ₖ Mᵢⱼ)`.
    pub first: Vec<DMatrix<f64>>,
    /// Second kind: `second[k][(i, j)] = Γᵏᵢⱼ = Σₗ (M⁻¹)ₖₗ Γₗᵢⱼ`.
    pub second: Vec<DMatrix<f64>>,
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
            &links,
            &mut composite,
            &mut forces,
            &mut m,
            &mut partials,
        );
        Ok((m, partials))
    }

    /// The Christoffel symbols of both kinds at `q`, from the analytic `∂ₖM`
    /// ([`DynamicLagrangian::mass_matrix_partials`]): the first kind
    /// `Γₗᵢⱼ = ½ (∂ᵢ Mₗⱼ + ∂ⱼ Mₗᵢ − ∂ₗ Mᵢⱼ)` (the one assembly,
    /// [`covariant_geom::connection::christoffel_first_kind_by`]) assembled straight into the
    /// right-hand-side block that the raise reads, one column per symmetric pair `i ≤ j`
    /// (`Γᵏᵢⱼ = Γᵏⱼᵢ`, so `n(n+1)/2` columns instead of `n²`), then the second kind by one
    /// solve `M X = [Γₗᵢⱼ]` with all right-hand sides at once ([`crate::dense::spd_solve`]:
    /// one factorization and a level-3 triangular solve, faer from `n = 6`, measured).
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries or `M(q)` is not positive definite.
    pub fn christoffel(&self, q: &[f64]) -> Result<DynamicChristoffel, MechanicsError> {
        let (m, dm) = self.mass_matrix_partials(q)?;
        let n = self.dof();
        let cols = n * (n + 1) / 2;
        let d: Vec<&[f64]> = dm.iter().map(|x| x.as_slice()).collect();
        // column p(i, j) = j (j + 1) / 2 + i (i ≤ j) holds Γₗᵢⱼ over l
        let mut rhs = DMatrix::<f64>::zeros(n, cols);
        let b = rhs.as_mut_slice();
        covariant_geom::connection::christoffel_first_kind_by(
            n,
            |k, i, j| d[k][i + n * j],
            |l, i, j, x| b[(j * (j + 1) / 2 + i) * n + l] = x,
        );
        let first = expand_pairs(b, n);
        spd_solve(&m, &mut rhs).map_err(|e| match e {
            DenseError::NotPositiveDefinite { pivot } => GeomError::NotPositiveDefinite {
                q: q.to_vec(),
                pivot: Some(pivot),
            },
            DenseError::Shape { .. } => unreachable!("M is n × n and the block has n rows"),
        })?;
        let second = expand_pairs(rhs.as_slice(), n);
        Ok(DynamicChristoffel { first, second })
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
    /// If `q` does not have `dof` finite entries; [`MechanicsError::UnknownLink`] if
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
            return Err(MechanicsError::UnknownLink(format!(
                "#{link} (the chain has {} links)",
                self.dof()
            )));
        }
        Ok(())
    }
}

/// The `n` symmetric matrices `out[k][(i, j)] = out[k][(j, i)] = x[(k, p(i, j))]` of a block
/// `x` (`n × n(n+1)/2`, column-major) with one column per pair `i ≤ j`,
/// `p(i, j) = j (j + 1) / 2 + i`.
fn expand_pairs(x: &[f64], n: usize) -> Vec<DMatrix<f64>> {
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
