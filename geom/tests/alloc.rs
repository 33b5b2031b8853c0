//! The fixed-size integrators do not allocate: every method of `integrate_with` on
//! `SVector<f64, N>` states, counted by the per-thread counting global allocator of mechanics'
//! `tests/support/counting_alloc.rs` (a binary of its own, as the allocator is global).

use covariant_geom::connection::{ConstantSpeed, Geodesic};
use covariant_geom::hamiltonian::Mechanical;
use covariant_geom::integrate::{IntegrateOptions, Method, integrate_with};
use covariant_geom::metric::Flat;
use covariant_geom::spaces::EmbeddedTorus;
use covariant_geom::submanifold::LevelSet;
use covariant_geom::{Real, ScalarField, SmoothMap};
use nalgebra::{DVector, SVector, Vector1, Vector2, Vector3};
#[path = "../../mechanics/tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// A spring `U = |q|² / 2`.
struct Spring;
impl ScalarField<3> for Spring {
    fn eval<T: Real>(&self, q: &SVector<T, 3>) -> T {
        (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) * 0.5
    }
}

/// The unit sphere `|q|² − 1`.
struct Sphere;
impl SmoothMap<3, 1> for Sphere {
    fn eval<T: Real>(&self, q: &SVector<T, 3>) -> SVector<T, 1> {
        Vector1::new(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] - 1.0)
    }
}

#[test]
fn the_counter_counts_a_run_time_sized_integration() {
    let sys =
        covariant_geom::integrate::FnSystem(|_t: f64, q: &DVector<f64>, _v: &DVector<f64>| -q);
    let (q0, v0) = (DVector::from_element(3, 1.0), DVector::zeros(3));
    let opts = IntegrateOptions::new(Method::rk4(0.1), 1.0);
    assert!(allocations(|| integrate_with(&sys, &q0, &v0, &opts, &mut |_| {}).unwrap()) > 0);
}

#[test]
fn fixed_size_integrators_do_not_allocate() {
    let torus = EmbeddedTorus::new(2.0, 1.0);
    let (q0, v0) = (Vector2::new(0.0, 0.3), Vector2::new(0.3, 0.8));
    let speed = ConstantSpeed {
        metric: &torus,
        value: 0.73,
    };
    let geodesic = Geodesic(&torus);
    for (name, opts) in [
        ("rk4", IntegrateOptions::new(Method::rk4(0.01), 2.0)),
        ("dopri5", IntegrateOptions::new(Method::dopri5(1e-10), 2.0)),
        ("dop853", IntegrateOptions::new(Method::dop853(1e-10), 2.0)),
        (
            "dop853 with a projection",
            IntegrateOptions::new(Method::dop853(1e-10), 2.0).projected_by(&speed),
        ),
        (
            "dopri5 with a projection",
            IntegrateOptions::new(Method::dopri5(1e-10), 2.0).projected_by(&speed),
        ),
        (
            "gauss_legendre",
            IntegrateOptions::new(Method::gauss_legendre(0.1), 2.0),
        ),
    ] {
        let mut end = q0;
        let n = allocations(|| {
            integrate_with(&geodesic, &q0, &v0, &opts, &mut |s| end = *s.q1).unwrap()
        });
        assert_eq!(n, 0, "{name}");
        assert!(end != q0, "{name} moved");
    }
    // DOP853's own dense output (three more stages on first use) and the sampled grid
    for (name, opts) in [
        ("dop853", IntegrateOptions::new(Method::dop853(1e-10), 2.0)),
        (
            "dop853 with a projection",
            IntegrateOptions::new(Method::dop853(1e-10), 2.0).projected_by(&speed),
        ),
        ("dopri5", IntegrateOptions::new(Method::dopri5(1e-10), 2.0)),
    ] {
        let mut mid = q0;
        let n = allocations(|| {
            integrate_with(&geodesic, &q0, &v0, &opts, &mut |s| {
                mid = s.interpolate(0.5 * (s.t0 + s.t1)).0 + s.interpolate(s.t1).0
            })
            .unwrap()
        });
        assert_eq!(n, 0, "{name} interpolated");
        assert!(mid != q0, "{name} interpolated moved");
    }
    let damped = Mechanical::new(&Flat, &Spring).damped(0.2);
    let (q0, v0) = (Vector3::new(0.6, 0.0, 0.8), Vector3::new(0.0, 1.0, 0.0));
    let sphere = LevelSet::new(&Flat, &Sphere);
    for (name, opts) in [
        (
            "conformal_gauss_legendre",
            IntegrateOptions::new(Method::conformal_gauss_legendre(0.1), 2.0),
        ),
        (
            "rattle",
            IntegrateOptions::new(Method::rattle(0.01), 2.0).constrained_by(&sphere),
        ),
    ] {
        let mut steps = 0;
        let n =
            allocations(|| integrate_with(&damped, &q0, &v0, &opts, &mut |_| steps += 1).unwrap());
        assert_eq!(n, 0, "{name}");
        assert!(steps >= 20, "{name}: {steps} steps");
    }
}
