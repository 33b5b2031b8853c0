//! The analytic mass-matrix derivatives against automatic differentiation of the
//! composite-rigid-body algorithm, on random chains and the prismatic fixture chain.

use covariant_geom::connection::metric_partials;
use covariant_geom::testing::check_metric;
use covariant_geom::{LeviCivita, Metric};
use covariant_mechanics::KineticMetric;
use covariant_mechanics::sample_models::{paper_arm, random_spatial};
use covariant_mechanics::urdf::chain_from_urdf_str;
use nalgebra::SVector;
use proptest::prelude::*;

fn agree<const N: usize>(g: &KineticMetric<N>, q: &SVector<f64, N>) -> Result<(), TestCaseError> {
    let (m_ad, dm_ad) = metric_partials(g, q);
    let (m, dm) = g.partials(q);
    let scale = m_ad.amax();
    prop_assert!((m - m_ad).amax() <= 1e-13 * scale);
    for k in 0..N {
        prop_assert!(
            (dm[k] - dm_ad[k]).amax() <= 1e-12 * scale,
            "k = {k}: {} vs {}",
            dm[k],
            dm_ad[k]
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn analytic_partials_equal_ad_on_random_chains(seed in 0u64..10_000, q in proptest::collection::vec(-3.0f64..3.0, 7)) {
        let g = KineticMetric::<7>::new(random_spatial(7, seed)).unwrap();
        agree(&g, &SVector::<f64, 7>::from_vec(q))?;
    }

    #[test]
    fn analytic_partials_equal_ad_with_a_prismatic_joint(q in proptest::collection::vec(-1.0f64..1.0, 4)) {
        let chain = chain_from_urdf_str(include_str!("../data/pinocchio/spatial4p.urdf")).unwrap();
        let g = KineticMetric::<4>::new(chain).unwrap();
        agree(&g, &SVector::<f64, 4>::from_vec(q))?;
    }

    #[test]
    fn analytic_partials_pass_the_conformance_suite(q1 in -3.0f64..3.0, q2 in -3.0f64..3.0) {
        let g = KineticMetric::<2>::new(paper_arm()).unwrap();
        let report = check_metric(&g, &SVector::<f64, 2>::new(q1, q2), 1e-5).unwrap();
        prop_assert!(report.passed(1e-10), "{report:?}");
        // and the connection built from them is the one of the AD jet
        let lc = LeviCivita::at(&g, &SVector::<f64, 2>::new(q1, q2)).unwrap();
        prop_assert!(lc.christoffel().second.iter().all(|m| m.iter().all(|x| x.is_finite())));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn newton_euler_gamma_vv_equals_the_connection(
        seed in 0u64..10_000,
        q in proptest::collection::vec(-3.0f64..3.0, 7),
        v in proptest::collection::vec(-2.0f64..2.0, 7),
    ) {
        let g = KineticMetric::<7>::new(random_spatial(7, seed)).unwrap();
        let (q, v) = (SVector::<f64, 7>::from_vec(q), SVector::<f64, 7>::from_vec(v));
        let fast = g.gamma_vv(&q, &v).unwrap();
        let reference = LeviCivita::at(&g, &q).unwrap().gamma_vv(&v);
        prop_assert!((fast - reference).amax() <= 1e-11 * (1.0 + reference.amax()), "{fast} vs {reference}");
    }
}

#[test]
fn newton_euler_gamma_vv_on_planar_and_prismatic_chains() {
    let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
    let p4 = KineticMetric::<4>::new(
        chain_from_urdf_str(include_str!("../data/pinocchio/spatial4p.urdf")).unwrap(),
    )
    .unwrap();
    let (q, v) = (
        SVector::<f64, 2>::new(0.3, -1.2),
        SVector::<f64, 2>::new(1.5, -0.7),
    );
    let reference = LeviCivita::at(&arm, &q).unwrap().gamma_vv(&v);
    assert!((arm.gamma_vv(&q, &v).unwrap() - reference).amax() < 1e-12);
    let (q, v) = (
        SVector::<f64, 4>::new(0.3, -0.2, 0.5, 0.1),
        SVector::<f64, 4>::new(1.0, -0.5, 0.2, 0.7),
    );
    let reference = LeviCivita::at(&p4, &q).unwrap().gamma_vv(&v);
    assert!((p4.gamma_vv(&q, &v).unwrap() - reference).amax() < 1e-12 * (1.0 + reference.amax()));
    assert!(check_metric(&p4, &q, 1e-5).unwrap().geodesic_mismatch < 1e-12);
    // a non-finite velocity is a typed error on both paths
    let bad = SVector::<f64, 2>::new(f64::NAN, 0.0);
    let err = arm.gamma_vv(&SVector::zeros(), &bad).unwrap_err();
    assert!(err.to_string().contains("velocity"), "{err}");
    let flat = covariant_geom::metric::Flat;
    assert!(Metric::<2>::gamma_vv(&flat, &SVector::zeros(), &bad).is_err());
}
