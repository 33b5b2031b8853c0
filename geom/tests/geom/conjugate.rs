//! Conjugate points of every multiplicity, against the round spheres' closed forms: along a
//! great circle of the unit n-sphere they come at t = kπ with multiplicity n − 1.

use approx::assert_relative_eq;
use covariant_geom::jacobi::{
    CONJUGATE_TOL, conjugate_points, first_conjugate_point, jacobi_fields,
};
use covariant_geom::metric::{Product, Pullback};
use covariant_geom::scalar::Lu;
use covariant_geom::spaces::{PoincareHalfPlane, SphereSpherical};
use covariant_geom::{Real, SmoothMap};
use nalgebra::{SMatrix, SVector, Vector2, Vector3, Vector4};
use std::f64::consts::{FRAC_PI_2, PI};

/// Hyperspherical coordinates (χ, θ, φ) of the unit 3-sphere in R⁴:
/// `ds² = dχ² + sin²χ (dθ² + sin²θ dφ²)`.
struct Hyperspherical;
impl SmoothMap<3, 4> for Hyperspherical {
    fn eval<T: Real>(&self, q: &SVector<T, 3>) -> SVector<T, 4> {
        let (sc, st) = (q[0].sin(), q[1].sin());
        Vector4::new(
            q[0].cos(),
            sc * q[1].cos(),
            sc * st * q[2].cos(),
            sc * st * q[2].sin(),
        )
    }
}

#[test]
fn round_two_sphere_conjugate_points_are_simple_at_multiples_of_pi() {
    let found = conjugate_points(
        &SphereSpherical::unit(),
        &Vector2::new(FRAC_PI_2, 0.3),
        &Vector2::new(0.0, 1.0),
        7.0,
        1e-10,
    )
    .unwrap();
    assert_eq!(found.len(), 2, "{found:?}");
    for (k, c) in found.iter().enumerate() {
        assert_relative_eq!(c.t, (k + 1) as f64 * PI, max_relative = 1e-8);
        assert_eq!(c.multiplicity, 1);
    }
}

#[test]
fn round_three_sphere_antipode_has_multiplicity_two() {
    let s3 = Pullback::induced(Hyperspherical);
    // the great circle χ = θ = π/2 at unit speed in φ
    let (q, v) = (
        Vector3::new(FRAC_PI_2, FRAC_PI_2, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
    );
    let found = conjugate_points(&s3, &q, &v, 4.0, 1e-10).unwrap();
    assert_eq!(found.len(), 1, "{found:?}");
    assert_relative_eq!(found[0].t, PI, max_relative = 1e-8);
    assert_eq!(found[0].multiplicity, 2);
    assert_relative_eq!(
        first_conjugate_point(&s3, &q, &v, 4.0, 1e-10)
            .unwrap()
            .unwrap(),
        PI,
        max_relative = 1e-8
    );
    // the determinant test could not see it: det J ∝ t sin² t keeps its sign through π
    let fields = jacobi_fields::<_, 3, 3>(
        &s3,
        &q,
        &v,
        &SMatrix::zeros(),
        &SMatrix::identity(),
        4.0,
        1e-10,
    )
    .unwrap();
    let signs: Vec<f64> = fields
        .j
        .iter()
        .skip(1)
        .map(|j| Lu::new(j).determinant().signum())
        .collect();
    assert!(signs.iter().all(|&s| s == signs[0]));
    // a tolerance below the integration error finds nothing
    assert!(fields.conjugate_points(1e-300).is_empty());
    // the fields' own detection at the default tolerance is what conjugate_points returned
    assert_eq!(fields.conjugate_points(CONJUGATE_TOL), found);
}

#[test]
fn product_of_spheres_counts_the_morse_index() {
    // S² × S², unit speed in the first factor and speed 2 in the second: the factors refocus
    // at π (first) and π/2, π, 3π/2 (second), so on (0, 5) the conjugate points are
    // π/2 (1), π (2: both factors), 3π/2 (1), and the Morse index is 4
    let m = Product::<_, _, 2, 2>::new(SphereSpherical::unit(), SphereSpherical::unit());
    let found = conjugate_points(
        &m,
        &Vector4::new(FRAC_PI_2, 0.0, FRAC_PI_2, 1.0),
        &Vector4::new(0.0, 1.0, 0.0, 2.0),
        5.0,
        1e-10,
    )
    .unwrap();
    let expected = [(FRAC_PI_2, 1), (PI, 2), (1.5 * PI, 1)];
    assert_eq!(found.len(), expected.len(), "{found:?}");
    for (c, (t, k)) in found.iter().zip(expected) {
        assert_relative_eq!(c.t, t, max_relative = 1e-8);
        assert_eq!(c.multiplicity, k);
    }
    assert_eq!(found.iter().map(|c| c.multiplicity).sum::<usize>(), 4);
}

#[test]
fn negative_curvature_has_no_conjugate_points_of_any_multiplicity() {
    let h2 = Product::<_, _, 2, 2>::new(PoincareHalfPlane, PoincareHalfPlane);
    let found = conjugate_points(
        &h2,
        &Vector4::new(0.0, 1.0, 0.5, 2.0),
        &Vector4::new(1.0, 0.2, 2.0, 0.0),
        4.0,
        1e-10,
    )
    .unwrap();
    assert!(found.is_empty(), "{found:?}");
}
