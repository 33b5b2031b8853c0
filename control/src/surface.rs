//! Surfaces `S = Φ⁻¹(0)` in the workspace and the configuration constraint `Ψ = Φ ∘ x`
//! (Section 3.4 of the paper).
//!
//! `Φ: R^D → R` is written once, generic over the scalar; built-ins are the plane (a line in the
//! plane), the sphere (a circle) and the axis-aligned ellipsoid (an ellipse, the paper's
//! example). The tool's constraint on the configuration space is `N = Ψ⁻¹(0) = x⁻¹(S)`.

use crate::contact::{ConstraintJet, ConstraintJetOf};
use crate::error::ControlError;
#[cfg(doc)]
use crate::tool::Tool;
use crate::tool::{ToolJet, ToolJetOf, ToolMap};
use covariant_geom::chart::second_jet;
use covariant_geom::{Real, SmoothMap};
use covariant_mechanics::model::JointAllocator;
use nalgebra::{DefaultAllocator, Dim, OVector, SMatrix, SVector, Vector1};

/// A function `Φ: R^D → R` whose zero set is a surface (curve, for `D = 2`) in the workspace.
pub trait Surface<const D: usize> {
    /// `Φ(x)`.
    fn phi<T: Real>(&self, x: &SVector<T, D>) -> T;

    /// `Φ(x)`, its gradient `∇Φ(x)` and its Hessian `∇²Φ(x)` at an `f64` point: by default one
    /// pass of second-order dual numbers through [`Surface::phi`].
    fn jet(&self, x: &SVector<f64, D>) -> (f64, SVector<f64, D>, SMatrix<f64, D, D>)
    where
        Self: Sized,
    {
        let (value, jac, hess) = second_jet(&PhiMap(self), x);
        (value[0], jac.transpose(), hess[0])
    }
}

/// A surface function as a smooth map `R^D → R¹`.
struct PhiMap<'a, S>(&'a S);

impl<S: Surface<D>, const D: usize> SmoothMap<D, 1> for PhiMap<'_, S> {
    fn eval<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, 1> {
        Vector1::new(self.0.phi(x))
    }
}

/// The plane (line) `n · x = c`: `Φ(x) = n · x − c`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane<const D: usize> {
    /// A normal vector (non-zero).
    pub normal: SVector<f64, D>,
    /// The offset `c`.
    pub offset: f64,
}

/// The sphere (circle) of radius `r` about `c`: `Φ(x) = |x − c|² − r²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere<const D: usize> {
    /// The centre.
    pub center: SVector<f64, D>,
    /// The radius `r > 0`.
    pub radius: f64,
}

/// The axis-aligned ellipsoid (ellipse) with semi-axes `a` about `c`:
/// `Φ(x) = Σᵢ ((xᵢ − cᵢ) / aᵢ)² − 1`. The paper's example is the ellipse with semi-axes
/// `(0.3, 0.6)` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid<const D: usize> {
    /// The centre.
    pub center: SVector<f64, D>,
    /// The semi-axes, all positive.
    pub semi_axes: SVector<f64, D>,
}

impl<const D: usize> Plane<D> {
    /// The plane `normal · x = offset`.
    ///
    /// # Errors
    /// If `normal` is zero or anything is not finite.
    pub fn new(normal: SVector<f64, D>, offset: f64) -> Result<Self, ControlError> {
        if !(normal.iter().all(|x| x.is_finite()) && offset.is_finite() && normal.norm() > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "plane",
                reason: "the normal must be non-zero and everything finite".into(),
            });
        }
        Ok(Plane { normal, offset })
    }
}

impl<const D: usize> Sphere<D> {
    /// The sphere of radius `radius` about `center`.
    ///
    /// # Errors
    /// If the radius is not positive or anything is not finite.
    pub fn new(center: SVector<f64, D>, radius: f64) -> Result<Self, ControlError> {
        if !(center.iter().all(|x| x.is_finite()) && radius.is_finite() && radius > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "sphere",
                reason: format!("radius must be positive and finite, got {radius}"),
            });
        }
        Ok(Sphere { center, radius })
    }
}

impl<const D: usize> Ellipsoid<D> {
    /// The ellipsoid with semi-axes `semi_axes` about `center`.
    ///
    /// # Errors
    /// If a semi-axis is not positive or anything is not finite.
    pub fn new(center: SVector<f64, D>, semi_axes: SVector<f64, D>) -> Result<Self, ControlError> {
        if !(center.iter().all(|x| x.is_finite())
            && semi_axes.iter().all(|a| a.is_finite() && *a > 0.0))
        {
            return Err(ControlError::InvalidParameter {
                name: "ellipsoid",
                reason: format!("semi-axes must be positive and finite, got {semi_axes:?}"),
            });
        }
        Ok(Ellipsoid { center, semi_axes })
    }
}

impl<const D: usize> Surface<D> for Plane<D> {
    fn phi<T: Real>(&self, x: &SVector<T, D>) -> T {
        let mut s = T::from(-self.offset);
        for i in 0..D {
            s += x[i] * self.normal[i];
        }
        s
    }
    /// Closed form: `∇Φ = n`, `∇²Φ = 0`.
    fn jet(&self, x: &SVector<f64, D>) -> (f64, SVector<f64, D>, SMatrix<f64, D, D>) {
        (self.phi(x), self.normal, SMatrix::zeros())
    }
}

impl<const D: usize> Surface<D> for Sphere<D> {
    fn phi<T: Real>(&self, x: &SVector<T, D>) -> T {
        let mut s = T::from(-self.radius * self.radius);
        for i in 0..D {
            let d = x[i] - self.center[i];
            s += d * d;
        }
        s
    }
    /// Closed form: `∇Φ = 2 (x − c)`, `∇²Φ = 2 I`.
    fn jet(&self, x: &SVector<f64, D>) -> (f64, SVector<f64, D>, SMatrix<f64, D, D>) {
        let d = x - self.center;
        (
            d.norm_squared() - self.radius * self.radius,
            d * 2.0,
            SMatrix::identity() * 2.0,
        )
    }
}

impl<const D: usize> Surface<D> for Ellipsoid<D> {
    fn phi<T: Real>(&self, x: &SVector<T, D>) -> T {
        let mut s = T::from(-1.0);
        for i in 0..D {
            let d = (x[i] - self.center[i]) / self.semi_axes[i];
            s += d * d;
        }
        s
    }
    /// Closed form: `∂ᵢΦ = 2 (xᵢ − cᵢ) / aᵢ²`, `∇²Φ = diag(2 / aᵢ²)`.
    fn jet(&self, x: &SVector<f64, D>) -> (f64, SVector<f64, D>, SMatrix<f64, D, D>) {
        let w = self.semi_axes.map(|a| 1.0 / (a * a));
        let d = x - self.center;
        (
            d.component_mul(&d).dot(&w) - 1.0,
            d.component_mul(&w) * 2.0,
            SMatrix::from_diagonal(&(w * 2.0)),
        )
    }
}

/// The configuration constraint `Ψ = Φ ∘ x` of a tool and a surface, as a smooth map
/// `Rᴺ → R¹` (a [`LevelSet`](covariant_geom::LevelSet) constraint).
#[derive(Clone, Copy, Debug)]
pub struct ToolConstraint<'a, const N: usize, const D: usize, S> {
    /// The tool map `x` (a tool frame on a model).
    pub tool: ToolMap<'a, N, D>,
    /// The surface function `Φ`.
    pub surface: &'a S,
}

impl<'a, const N: usize, const D: usize, S: Surface<D>> ToolConstraint<'a, N, D, S> {
    /// The constraint `Ψ = Φ ∘ x` of `tool` (a frame evaluated on a model, [`Tool::on`]) and
    /// `surface`.
    ///
    /// # Example
    /// ```
    /// use covariant_control::{Sphere, Tool, ToolConstraint};
    /// use covariant_geom::SmoothMap;
    /// use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
    /// use nalgebra::Vector2;
    /// let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
    /// let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    /// let circle = Sphere::new(Vector2::zeros(), 0.5).unwrap();
    /// let psi = ToolConstraint::new(tool.on(&arm), &circle);
    /// // Stretched along x the tool is at (1, 0): Ψ = 1² − 0.5².
    /// assert!((psi.value(&Vector2::zeros())[0] - 0.75).abs() < 1e-15);
    /// ```
    pub fn new(tool: ToolMap<'a, N, D>, surface: &'a S) -> Self {
        ToolConstraint { tool, surface }
    }

    /// `Ψ(q)`, `dΨ(q)` and the Hessian-vector product `∇²Ψ(q) v` by the chain rule through
    /// the tool's jet (no second-order duals through the kinematics):
    ///
    /// ```text
    /// dΨ = Jᵀ ∇Φ,      ∇²Ψ v = Jᵀ ∇²Φ (J v) + (D_v J)ᵀ ∇Φ,
    /// ```
    ///
    /// with `J = dx_q` and `D_v J` from [`Tool::jet_from`].
    pub fn jet_from(&self, tool: &ToolJet<N, D>, v: &SVector<f64, N>) -> ConstraintJet<N> {
        constraint_jet(self.surface, tool, v)
    }
}

/// The jet of `Ψ = Φ ∘ x` at `q` along `v` from the tool's jet there, for a chain of either size
/// (see [`ToolConstraint::jet_from`] for the formula).
pub fn constraint_jet<Q: Dim, const D: usize, S: Surface<D>>(
    surface: &S,
    tool: &ToolJetOf<Q, D>,
    v: &OVector<f64, Q>,
) -> ConstraintJetOf<Q>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    let (value, grad_phi, hess_phi) = surface.jet(&tool.position);
    let j = &tool.jacobian;
    ConstraintJetOf {
        value,
        differential: j.tr_mul(&grad_phi),
        hessian_v: j.tr_mul(&(hess_phi * (j * v))) + tool.jacobian_rate.tr_mul(&grad_phi),
    }
}

impl<const N: usize, const D: usize, S: Surface<D>> SmoothMap<N, 1>
    for ToolConstraint<'_, N, D, S>
{
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, 1> {
        Vector1::new(self.surface.phi(&self.tool.eval(q)))
    }
}
