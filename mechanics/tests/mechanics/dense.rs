//! `dense::spd_solve` on both sides of its nalgebra/faer switch: the backward error of the solve
//! (the identity `M X = B`), agreement with nalgebra's own Cholesky solve, and the typed errors
//! with the failing pivot.

use covariant_mechanics::dense::{DenseError, FAER_FROM, spd_inverse_times, spd_solve, uses_faer};
use covariant_mechanics::sample_models::random_spatial;
use nalgebra::DMatrix;

/// The mass matrix of a random spatial chain with `n` joints at a fixed configuration.
fn mass_matrix(n: usize) -> DMatrix<f64> {
    let q: Vec<f64> = (0..n).map(|k| (0.37 * k as f64).sin() * 2.0).collect();
    random_spatial(n, n as u64).mass_matrix_dyn(&q).unwrap()
}

fn rhs(n: usize, cols: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, cols, |i, j| ((i * 7 + j * 13) % 17) as f64 - 8.0)
}

#[test]
fn spd_solve_solves_on_both_sides_of_the_switch() {
    let mut sides = [false; 2];
    for n in [1, 2, 5, 7, FAER_FROM - 1, FAER_FROM, FAER_FROM + 1, 120] {
        let m = mass_matrix(n);
        for cols in [1, 3, n * (n + 1) / 2] {
            sides[uses_faer(n, cols) as usize] = true;
            let b = rhs(n, cols);
            let mut x = b.clone();
            spd_solve(&m, &mut x).unwrap();
            // backward error ‖M X − B‖ / (n ‖M‖ ‖X‖): Cholesky is backward stable, so this is a
            // few ulps (1e-14 is about 45 ε)
            let backward = (&m * &x - &b).amax() / (m.amax() * x.amax() * n as f64);
            assert!(backward < 1e-14, "n = {n}, cols = {cols}: {backward:.3e}");
            let want = m.clone().cholesky().unwrap().solve(&b);
            let err = (&x - &want).amax() / want.amax();
            assert!(err < 1e-9, "n = {n}, cols = {cols}: vs nalgebra {err:.3e}");
        }
    }
    assert_eq!(sides, [true, true], "both libraries ran");
}

#[test]
fn spd_solve_names_the_failing_pivot() {
    // one right-hand side: nalgebra below FAER_FROM, faer above
    for n in [4, FAER_FROM + 10] {
        let k = n / 2;
        let mut m = mass_matrix(n);
        m[(k, k)] = -1.0;
        let mut b = rhs(n, 1);
        assert_eq!(
            spd_solve(&m, &mut b),
            Err(DenseError::NotPositiveDefinite { pivot: k }),
            "n = {n}"
        );
        let mut m = mass_matrix(n);
        m[(k + 1, k)] = f64::NAN;
        let err = spd_solve(&m, &mut b).unwrap_err();
        assert!(
            matches!(err, DenseError::NotPositiveDefinite { pivot } if pivot == k + 1),
            "n = {n}: {err}"
        );
    }
    let mut b = rhs(3, 1);
    assert_eq!(
        spd_solve(&DMatrix::identity(4, 4), &mut b),
        Err(DenseError::Shape {
            matrix: (4, 4),
            rhs_rows: 3
        })
    );
    assert!(
        spd_solve(&DMatrix::zeros(3, 4), &mut b)
            .unwrap_err()
            .to_string()
            .contains("3 x 4")
    );
}

/// `spd_inverse_times` (factor, inverse, one product) against `spd_solve` on both sides of the
/// switch, its backward error, and its typed errors (shape, not positive definite).
#[test]
fn spd_inverse_times_agrees_with_the_solve_on_both_sides_of_the_switch() {
    let mut sides = [false; 2];
    for n in [1, 3, 7, 20, 50, FAER_FROM + 1] {
        let m = mass_matrix(n);
        for cols in [1, n * (n + 1) / 2] {
            sides[uses_faer(n, cols) as usize] = true;
            let b = rhs(n, cols);
            let mut x = DMatrix::zeros(n, cols);
            spd_inverse_times(&m, &b, &mut x).unwrap();
            let mut want = b.clone();
            spd_solve(&m, &mut want).unwrap();
            let err = (&x - &want).amax() / want.amax();
            assert!(err < 1e-9, "n = {n}, cols = {cols}: vs the solve {err:.3e}");
            // the explicit inverse is not backward stable like the solve: bound the residual by
            // the condition of M (here at most about 1e6) times the rounding
            let backward = (&m * &x - &b).amax() / (m.amax() * x.amax() * n as f64);
            assert!(backward < 1e-10, "n = {n}, cols = {cols}: {backward:.3e}");
        }
    }
    assert_eq!(sides, [true, true], "both libraries ran");
    let m = mass_matrix(4);
    let mut wrong = DMatrix::zeros(4, 2);
    assert!(matches!(
        spd_inverse_times(&m, &rhs(4, 3), &mut wrong),
        Err(DenseError::Shape { .. })
    ));
    let bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
    let mut x = DMatrix::zeros(2, 1);
    assert_eq!(
        spd_inverse_times(&bad, &rhs(2, 1), &mut x),
        Err(DenseError::NotPositiveDefinite { pivot: 1 })
    );
    let mut x = DMatrix::zeros(7, 28);
    let mut bad = mass_matrix(7);
    bad[(6, 6)] = -1.0;
    assert!(matches!(
        spd_inverse_times(&bad, &rhs(7, 28), &mut x),
        Err(DenseError::NotPositiveDefinite { pivot: 6 })
    ));
}
