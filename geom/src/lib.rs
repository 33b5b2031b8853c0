//! # covariant-geom
//!
//! Riemannian (and pseudo-Riemannian) geometry in charts, with every derivative by forward-mode
//! automatic differentiation. Write the metric matrix `G(q)` once, generic over the scalar
//! ([`Real`]); get from it the Levi-Civita connection (Christoffel symbols, covariant derivatives,
//! geodesics, the exponential map, parallel transport), gradients and covariant Hessians,
//! curvature (Riemann, Ricci, scalar, sectional, Gaussian), level-set submanifolds (normal spaces,
//! g-orthogonal projections, the second fundamental form) and integrators for second-order
//! systems on a chart.
//!
//! Dimensions are const generics, so fixed-size problems live on the stack.
//!
//! ```
//! use covariant_geom::{Curvature, LeviCivita, Metric, Real};
//! use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
//!
//! /// The hyperbolic plane: G = I / y² on y > 0.
//! struct HalfPlane;
//! impl Metric<2> for HalfPlane {
//!     fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
//!         let w = (q[1] * q[1]).recip();
//!         Matrix2::new(w, T::zero(), T::zero(), w)
//!     }
//! }
//!
//! let q = Vector2::new(0.3, 2.0);
//! let gamma = LeviCivita::at(&HalfPlane, &q).unwrap().christoffel();
//! assert!((gamma.second[1][(0, 0)] - 1.0 / q[1]).abs() < 1e-14); // Γʸₓₓ = 1/y
//! let k = Curvature::at(&HalfPlane, &q).unwrap().gaussian();
//! assert!((k + 1.0).abs() < 1e-12); // constant curvature −1
//! ```
//!
//! Metrics of any signature declare it ([`Metric::SIGNATURE`]); the logarithm and distance come
//! by shooting on the exponential map with Jacobi fields ([`log`], [`jacobi`]), with closed
//! forms on S² and SO(3) ([`spaces::S2`], [`spaces::SO3`]):
//!
//! ```
//! use covariant_geom::{Curvature, connection::exp, log::{LogOptions, log}};
//! use covariant_geom::spaces::{EmbeddedTorus, S2, Schwarzschild};
//! use nalgebra::{Vector2, Vector3, Vector4};
//!
//! // Schwarzschild (G = c = 1, M = 1): Kretschmann scalar 48 M² / r⁶
//! let k = Curvature::at(&Schwarzschild::new(1.0), &Vector4::new(0.0, 3.0, 1.0, 0.0)).unwrap();
//! assert!((k.kretschmann() - 48.0 / 729.0).abs() < 1e-12);
//!
//! // the logarithm of a metric with no closed form inverts its exponential
//! let torus = EmbeddedTorus::new(2.0, 1.0);
//! let (q, v) = (Vector2::new(0.3, 0.2), Vector2::new(0.6, 0.9));
//! let p = exp(&torus, &q, &v, 1e-13).unwrap();
//! assert!((log(&torus, &q, &p, &LogOptions::default()).unwrap() - v).norm() < 1e-10);
//!
//! // closed form on the unit sphere
//! let w = S2::log(&Vector3::z(), &Vector3::x()).unwrap();
//! assert!((w.norm() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
//! ```
//!
//! See [`notation`] for index orders and sign conventions.

#![warn(missing_docs)]

pub mod calculus;
pub mod chart;
pub mod connection;
pub mod curvature;
pub mod error;
pub mod integrate;
pub mod jacobi;
pub mod log;
pub mod mean;
pub mod metric;
pub mod scalar;
pub mod spaces;
pub mod submanifold;
pub mod testing;

#[doc = include_str!("notation.md")]
pub mod notation {}

pub use chart::{Chart, Coordinate, ScalarField, SmoothMap, Transition};
pub use connection::{Christoffel, LeviCivita};
pub use curvature::Curvature;
pub use error::GeomError;
pub use metric::Metric;
pub use scalar::Real;
pub use submanifold::LevelSet;
