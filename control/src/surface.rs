//! Surfaces `S = Φ⁻¹(0)` in the workspace and the configuration constraint `Ψ = Φ ∘ x`
//! (Section 3.4 of the paper).
//!
//! `Φ: R^D → R` is written once, generic over the scalar; built-ins are the plane (a line in the
//! plane), the sphere (a circle) and the axis-aligned ellipsoid (an ellipse, the paper's
//! example). The tool's constraint on the configuration space is `N = Ψ⁻¹(0) = x⁻¹(S)`.
//!
//! Several constraints `Φ = (Φ₁, …, Φ_c): R^D → Rᶜ` hold the tool on the intersection of their
//! zero sets ([`Surfaces`]): every [`Surface`] is the case `c = 1`, an array `[S; c]` or a pair
//! `(A, B)` of surfaces is their intersection. A line in space is two planes
//! ([`line_in_space`]), a circle in space a sphere and a plane through its centre
//! ([`circle_in_space`]).

use crate::contact::{ConstraintJet, ConstraintJetOf};
use crate::error::ControlError;
#[cfg(doc)]
use crate::tool::Tool;
use crate::tool::{ToolJet, ToolJetOf, ToolMap};
use covariant_geom::chart::second_jet;
use covariant_geom::{Real, SmoothMap};
use covariant_mechanics::model::JointAllocator;
use nalgebra::{DefaultAllocator, Dim, OVector, SMatrix, SVector, Vector1, Vector3};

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

/// `c` workspace constraints `Φ = (Φ₁, …, Φ_c): R^D → Rᶜ`: the tool is held on the
/// intersection of their zero sets, a submanifold of codimension `c` where the gradients
/// `∇Φₐ` are independent. Implemented by every [`Surface`] (`c = 1`), by arrays `[S; c]` and
/// by pairs `(A, B)` of surfaces.
pub trait Surfaces<const D: usize, const C: usize> {
    /// `Φ(x)`.
    fn phis<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, C>;

    /// Each `Φₐ(x)` with its gradient and Hessian at an `f64` point.
    fn jets(&self, x: &SVector<f64, D>) -> [(f64, SVector<f64, D>, SMatrix<f64, D, D>); C];
}

impl<const D: usize, S: Surface<D>> Surfaces<D, 1> for S {
    fn phis<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, 1> {
        Vector1::new(self.phi(x))
    }
    fn jets(&self, x: &SVector<f64, D>) -> [(f64, SVector<f64, D>, SMatrix<f64, D, D>); 1] {
        [self.jet(x)]
    }
}

impl<const D: usize, const C: usize, S: Surface<D>> Surfaces<D, C> for [S; C] {
    fn phis<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, C> {
        SVector::from_fn(|a, _| self[a].phi(x))
    }
    fn jets(&self, x: &SVector<f64, D>) -> [(f64, SVector<f64, D>, SMatrix<f64, D, D>); C] {
        std::array::from_fn(|a| self[a].jet(x))
    }
}

impl<const D: usize, A: Surface<D>, B: Surface<D>> Surfaces<D, 2> for (A, B) {
    fn phis<T: Real>(&self, x: &SVector<T, D>) -> SVector<T, 2> {
        nalgebra::Vector2::new(self.0.phi(x), self.1.phi(x))
    }
    fn jets(&self, x: &SVector<f64, D>) -> [(f64, SVector<f64, D>, SMatrix<f64, D, D>); 2] {
        [self.0.jet(x), self.1.jet(x)]
    }
}

/// The straight line `{p + s d}` in space as two planes through it, with unit normals `n₁, n₂`
/// orthogonal to `d` and to each other (so the two constraint gradients are independent
/// wherever the tool Jacobian has full rank).
///
/// # Example
/// ```
/// use covariant_control::{Surfaces, line_in_space};
/// use nalgebra::{Vector2, Vector3};
/// let line = line_in_space(Vector3::new(0.1, 0.2, 0.3), Vector3::new(1.0, 1.0, 0.0)).unwrap();
/// let on: Vector2<f64> = line.phis(&Vector3::new(0.1 + 2.0, 0.2 + 2.0, 0.3));
/// assert!(on.norm() < 1e-14);
/// let off: Vector2<f64> = line.phis(&Vector3::new(0.1, 0.2, 1.3));
/// assert!((off.norm() - 1.0).abs() < 1e-14);
/// ```
///
/// # Errors
/// If the direction is zero or anything is not finite.
pub fn line_in_space(
    point: Vector3<f64>,
    direction: Vector3<f64>,
) -> Result<[Plane<3>; 2], ControlError> {
    let norm = direction.norm();
    if !(point.iter().all(|x| x.is_finite()) && norm.is_finite() && norm > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "line",
            reason: format!(
                "the direction must be non-zero and everything finite, got point {point:?}, \
                 direction {direction:?}"
            ),
        });
    }
    let [n1, n2] = normal_pair(&(direction / norm));
    Ok([
        Plane::new(n1, n1.dot(&point))?,
        Plane::new(n2, n2.dot(&point))?,
    ])
}

/// The circle of radius `r` about `c` in the plane through `c` with normal `n`, as the sphere
/// `|x − c|² = r²` and the plane `n · (x − c) = 0`.
///
/// # Example
/// ```
/// use covariant_control::{Surfaces, circle_in_space};
/// use nalgebra::Vector3;
/// let circle = circle_in_space(Vector3::zeros(), Vector3::z(), 0.5).unwrap();
/// let on: nalgebra::Vector2<f64> = circle.phis(&Vector3::new(0.3, 0.4, 0.0));
/// assert!(on.norm() < 1e-15);
/// ```
///
/// # Errors
/// If the radius is not positive, the normal is zero, or anything is not finite.
pub fn circle_in_space(
    center: Vector3<f64>,
    normal: Vector3<f64>,
    radius: f64,
) -> Result<(Sphere<3>, Plane<3>), ControlError> {
    let sphere = Sphere::new(center, radius)?;
    let plane = Plane::new(normal, normal.dot(&center))?;
    Ok((sphere, plane))
}

/// Two unit vectors completing a unit `d` to an orthonormal frame.
fn normal_pair(d: &Vector3<f64>) -> [Vector3<f64>; 2] {
    // the coordinate axis least aligned with d
    let i = d.iamin();
    let e = Vector3::ith(i, 1.0);
    let n1 = (e - d * d[i]).normalize();
    [n1, d.cross(&n1)]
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

impl<'a, const N: usize, const D: usize, S> ToolConstraint<'a, N, D, S> {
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
    pub fn jet_from(&self, tool: &ToolJet<N, D>, v: &SVector<f64, N>) -> ConstraintJet<N>
    where
        S: Surface<D>,
    {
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
    jet_through(surface.jet(&tool.position), tool, v)
}

/// The jets of `Ψₐ = Φₐ ∘ x` for `c` constraints at `q` along `v` from the tool's jet there,
/// for a chain of either size (each as [`constraint_jet`]).
pub fn constraint_jets<Q: Dim, const D: usize, const C: usize, S: Surfaces<D, C>>(
    surfaces: &S,
    tool: &ToolJetOf<Q, D>,
    v: &OVector<f64, Q>,
) -> [ConstraintJetOf<Q>; C]
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    surfaces
        .jets(&tool.position)
        .map(|phi| jet_through(phi, tool, v))
}

/// `dΨ = Jᵀ ∇Φ`, `∇²Ψ v = Jᵀ ∇²Φ (J v) + (D_v J)ᵀ ∇Φ` from `Φ`'s jet at the tool point.
#[inline]
fn jet_through<Q: Dim, const D: usize>(
    (value, grad_phi, hess_phi): (f64, SVector<f64, D>, SMatrix<f64, D, D>),
    tool: &ToolJetOf<Q, D>,
    v: &OVector<f64, Q>,
) -> ConstraintJetOf<Q>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    let j = &tool.jacobian;
    ConstraintJetOf {
        value,
        differential: j.tr_mul(&grad_phi),
        hessian_v: j.tr_mul(&(hess_phi * (j * v))) + tool.jacobian_rate.tr_mul(&grad_phi),
    }
}

impl<const N: usize, const D: usize, const C: usize, S: Surfaces<D, C>> SmoothMap<N, C>
    for ToolConstraint<'_, N, D, S>
{
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, C> {
        self.surface.phis(&self.tool.eval(q))
    }
}
