//! The printed findings and `summary.json` of a report built by hand: counts per kind, each
//! connected component printed once with its dimension, full lists in the JSON.

use covariant_app::scenario::summary::{COMPONENTS_PRINTED, kind_counts};
use covariant_app::scenario::{ComponentRow, EquilibriumRow, RunReport, Trajectory};
use covariant_control::equilibria::Kind;

fn row(q: f64, kind: Kind, spurious: bool) -> EquilibriumRow {
    EquilibriumRow {
        q: vec![q, -q, 0.5 * q],
        tool: vec![0.0, 0.8],
        morse_index: match kind {
            Kind::Saddle(i) => i,
            _ => 0,
        },
        kind,
        spurious,
        outside_range: Vec::new(),
    }
}

fn report(equilibria: Vec<EquilibriumRow>, components: Vec<ComponentRow>) -> RunReport {
    RunReport {
        name: "arm".into(),
        x_d: vec![0.0, 0.8],
        parameters: String::new(),
        error: None,
        notes: vec!["a note".into()],
        hypotheses: Vec::new(),
        final_q: Vec::new(),
        final_v: Vec::new(),
        final_tool: Vec::new(),
        target_distance: None,
        final_error: None,
        settling_time: None,
        max_constraint_drift: None,
        final_orientation_error: None,
        energy_monotone: None,
        equilibria,
        components,
        contact: None,
        trajectory: Trajectory::default(),
        real: None,
    }
}

/// 30 samples of one self-motion manifold and two isolated points: the manifold is one line.
#[test]
fn a_manifold_is_printed_once_with_its_dimension() {
    let mut eq: Vec<EquilibriumRow> = (0..30)
        .map(|i| row(f64::from(i) * 0.1, Kind::Degenerate, true))
        .collect();
    eq.push(row(2.0, Kind::Minimum, false));
    eq.push(row(2.5, Kind::Saddle(1), true));
    let components = vec![
        ComponentRow {
            dimension: 0,
            morse_index: 0,
            value: 0.0,
            spurious: false,
            members: vec![30],
        },
        ComponentRow {
            dimension: 1,
            morse_index: 0,
            value: 12.5,
            spurious: true,
            members: (0..30).collect(),
        },
        ComponentRow {
            dimension: 0,
            morse_index: 1,
            value: 20.0,
            spurious: true,
            members: vec![31],
        },
    ];
    let r = report(eq, components);
    let lines = r.findings();
    // the note, the counts, the manifold (isolated points are in the counts)
    assert_eq!(lines.len(), 1 + 1 + 1, "{lines:#?}");
    assert_eq!(lines[0], "arm: a note");
    assert_eq!(
        lines[1],
        "arm: 32 equilibria (30 degenerate, 1 minimum, 1 saddle (index 1)) in 3 connected component(s), 2 of them isolated points"
    );
    let manifold: Vec<&String> = lines.iter().filter(|l| l.contains("dimensional")).collect();
    assert_eq!(manifold.len(), 1, "{lines:#?}");
    assert!(manifold[0].contains("1-dimensional") && manifold[0].contains("30 samples"));
    assert!(manifold[0].contains("spurious"));
    let json = r.summary_json();
    assert_eq!(json["equilibria"].as_array().unwrap().len(), 32);
    assert_eq!(json["components"].as_array().unwrap().len(), 3);
    assert_eq!(
        json["components"][1]["members"].as_array().unwrap().len(),
        30
    );
    assert_eq!(json["components"][1]["dimension"], 1);
    assert_eq!(json["equilibrium_counts"]["degenerate"], 30);
    assert_eq!(json["equilibria"][31]["kind"], "saddle (index 1)");
}

/// Without components the spurious equilibria are counted with at most three examples; with
/// many components only the first few are described.
#[test]
fn long_lists_are_cut_to_examples() {
    let eq: Vec<EquilibriumRow> = (0..40)
        .map(|i| row(f64::from(i) * 0.01, Kind::Saddle(1), true))
        .collect();
    let r = report(eq.clone(), Vec::new());
    let lines = r.findings();
    assert_eq!(lines.len(), 2);
    assert!(lines[1].contains("40 spurious"), "{}", lines[1]);
    assert_eq!(lines[1].matches("θ = (").count(), 3, "{}", lines[1]);
    assert!(lines[1].ends_with(", …"));
    // 20 manifolds of two samples each
    let components: Vec<ComponentRow> = (0..20)
        .map(|i| ComponentRow {
            dimension: 1,
            morse_index: 1,
            value: i as f64,
            spurious: true,
            members: vec![2 * i, 2 * i + 1],
        })
        .collect();
    let lines = report(eq, components).findings();
    assert_eq!(lines.len(), 2 + COMPONENTS_PRINTED + 1, "{lines:#?}");
    assert!(lines.last().unwrap().contains("15 more"), "{lines:#?}");
}

#[test]
fn kind_counts_in_order_of_appearance() {
    let kinds = [
        Kind::Saddle(1),
        Kind::Minimum,
        Kind::Saddle(1),
        Kind::Saddle(2),
        Kind::Minimum,
    ];
    assert_eq!(
        kind_counts(&kinds),
        vec![
            (Kind::Saddle(1), 2),
            (Kind::Minimum, 2),
            (Kind::Saddle(2), 1)
        ]
    );
}
