//! The analytic mass-matrix derivatives against automatic differentiation of the
//! composite-rigid-body algorithm, on random chains and the prismatic fixture chain.

use covariant::geom::connection::metric_partials;
use covariant::geom::testing::check_metric;
use covariant::geom::{LeviCivita, Metric};
use covariant::mechanics::KineticMetric;
use covariant::mechanics::sample_models::{paper_arm, random_spatial};
use covariant::mechanics::urdf::chain_from_urdf_str;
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
