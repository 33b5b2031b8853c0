//! Several constraints and one-sided contact through scenario files: `[[surface]]` arrays,
//! `unilateral = true`, the shipped `line-spatial6` and `liftoff-planar2` runs, their
//! `summary.json` entries and the contact-force figure.

use covariant_app::report::write_figures;
use covariant_app::scenario::{Scenario, ScenarioError, run};
use std::path::{Path, PathBuf};

fn shipped(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../examples/scenarios")
        .join(format!("{name}.toml"));
    Scenario::from_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("covariant-contact-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The 6-joint fixture chain holds its tool on a line in space (two planes, `[[surface]]`)
/// and reaches the target on it: the distance to both planes stays at the integrator's error.
#[test]
fn line_spatial6_holds_the_tool_on_the_line_and_arrives() {
    let s = shipped("line-spatial6");
    assert_eq!(s.surface.len(), 2);
    let report = run(&s).unwrap();
    assert!(report.error.is_none(), "{:?}", report.error);
    let drift = report.max_constraint_drift.unwrap();
    assert!(drift < 1e-7, "max |Psi| = {drift:e}");
    assert!(
        report.final_error.unwrap() < 1e-3,
        "{:?}",
        report.final_error
    );
    assert_eq!(report.energy_monotone, Some(true));
    // the summary has no contact entries for a bilateral run
    let json = report.summary_json();
    assert!(json["liftoff_times"].is_null());
    // the equilibrium analysis on N of codimension 2 ran: the goal set x⁻¹(x_d) appears as
    // components of dimension N − D = 3 (the chain is redundant by 3 for a tool point)
    assert!(
        report.notes.iter().all(|n| !n.contains("not implemented")),
        "{:?}",
        report.notes
    );
    assert!(!report.equilibria.is_empty(), "{:?}", report.notes);
    assert!(
        report
            .components
            .iter()
            .any(|c| !c.spurious && c.dimension == 3 && c.morse_index == 0),
        "{:?}",
        report.components
    );
}

/// The paper's arm on a one-sided disc lifts off at least once and lands at least once; each
/// plastic impact loses energy, `E` never increases, the tool never enters the disc, and
/// `summary.json` lists the times and the energies; the contact-force figure is written.
#[test]
fn liftoff_planar2_lifts_off_and_lands() {
    let s = shipped("liftoff-planar2");
    let report = run(&s).unwrap();
    assert!(report.error.is_none(), "{:?}", report.error);
    let contact = report.contact.as_ref().expect("one-sided contact");
    assert!(!contact.liftoff_times.is_empty(), "{contact:?}");
    assert!(!contact.touchdown_times.is_empty(), "{contact:?}");
    assert_eq!(contact.energy_lost.len(), contact.touchdown_times.len());
    assert!(contact.energy_lost.iter().all(|&e| e > 0.0));
    assert!(contact.touchdown_times[0] > contact.liftoff_times[0]);
    assert_eq!(report.energy_monotone, Some(true));
    // Φ = |x − c|² − r² ≥ 0 along the run
    assert!(report.trajectory.psi.iter().all(|&phi| phi >= -1e-9));
    let json = report.summary_json();
    assert_eq!(
        json["liftoff_times"].as_array().unwrap().len(),
        contact.liftoff_times.len()
    );
    assert_eq!(
        json["impact_energy_lost"].as_array().unwrap().len(),
        contact.touchdown_times.len()
    );
    let dir = temp_dir("liftoff");
    let written = write_figures(&report, &dir).unwrap();
    let force = written
        .iter()
        .find(|p| p.to_string_lossy().ends_with("contact-force"))
        .expect("the contact-force figure");
    assert!(force.with_extension("svg").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

fn planar(surfaces: &str, kind: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml(&format!(
        "name = \"s\"\n[robot]\nkind = \"planar\"\nmasses = [1.0, 1.0]\nlengths = [0.5, 0.5]\n\
         [controller]\nkind = \"{kind}\"\nk1 = 10.0\nk = 5.0\n[target]\nx = [0.6, 0.0]\n\
         [initial]\nq = [0.1, 0.2]\n{surfaces}"
    ))
}

/// One `[surface]` table and an array of `[[surface]]` tables both parse; three constraints, a
/// one-sided surface under the constrained law, or a bilateral one under the regulator are
/// typed setup errors naming `surface`.
#[test]
fn surface_arrays_and_unilateral_flags_are_checked() {
    let one = planar(
        "[surface]\nkind = \"line\"\nnormal = [1.0, 0.0]\noffset = 0.6\n",
        "constrained",
    )
    .unwrap();
    assert_eq!(one.surface.len(), 1);
    assert!(!one.surface[0].unilateral());
    let line = "[[surface]]\nkind = \"line\"\nnormal = [1.0, 0.0]\noffset = 0.6\n";
    let two = planar(&line.repeat(2), "constrained").unwrap();
    assert_eq!(two.surface.len(), 2);
    let err = |s: Scenario| run(&s).unwrap_err().to_string();
    assert!(err(planar(&line.repeat(3), "constrained").unwrap()).contains("surface"));
    let one_sided =
        "[surface]\nkind = \"line\"\nnormal = [1.0, 0.0]\noffset = 0.6\nunilateral = true\n";
    assert!(err(planar(one_sided, "constrained").unwrap()).contains("unilateral"));
    assert!(err(planar(line, "regulator").unwrap()).contains("surface"));
    // a planar arm on two crossing lines: the library's degenerate case, in the report
    let crossing = "[[surface]]\nkind = \"line\"\nnormal = [1.0, 0.0]\noffset = 0.9\n\
                    [[surface]]\nkind = \"line\"\nnormal = [0.0, 1.0]\noffset = 0.3\n";
    let mut s = planar(crossing, "constrained").unwrap();
    s.initial.q = vec![0.0, 0.8f64.acos()]; // the tool at (0.9, 0.3), where the lines cross
    s.analysis.equilibria = false;
    let report = run(&s).unwrap();
    let e = report.error.unwrap_or_default();
    assert!(e.contains("isolated points"), "{e}");
    // a mistyped surface keeps its own error message through the one-or-many reader
    let bad = planar(
        "[surface]\nkind = \"line\"\nnormal = [1.0, 0.0]\nofset = 0.6\n",
        "constrained",
    );
    assert!(bad.unwrap_err().to_string().contains("ofset"));
}
