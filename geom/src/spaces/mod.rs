//! Built-in manifolds: each type is a chart, its metric in that chart and, where it has one, its
//! standard embedding (a [`SmoothMap`](crate::SmoothMap) into R³ whose pullback metric equals
//! the closed-form metric, which the tests check).

mod atlases;
mod euclidean;
mod hyperbolic;
mod lorentzian;
mod rotation;
mod sphere;
mod torus;

pub use atlases::{
    SphereSphericalAtlas, SphereStereographicAtlas, SphericalAxisChange, StereographicInversion,
    TwoChartAtlas,
};
pub use euclidean::{Euclidean, Polar, PolarToCartesian};
pub use hyperbolic::PoincareHalfPlane;
pub use lorentzian::{
    BoundOrbit, DeSitter, EddingtonFinkelstein, LightRay, Minkowski, Schwarzschild,
    SchwarzschildToEddingtonFinkelstein,
};
pub use rotation::SO3;
pub use sphere::{S2, SphereSpherical, SphereStereographic, SphericalToStereographic};
pub use torus::{Circle, EmbeddedTorus, FlatTorus};
