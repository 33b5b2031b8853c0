//! The file format: shipped files and old spellings parse, names stay plain file stems, and
//! errors keep their source.

use covariant_app::scenario::{
    Integrator, NameProblem, PAPER_SCENARIOS, Scenario, ScenarioError, SurfaceSpec, run,
};
use std::error::Error as _;

fn simulation_1() -> &'static str {
    PAPER_SCENARIOS[0].1
}

/// Every shipped scenario file parses (the paper's six in `app/scenarios/` and the examples in
/// `examples/scenarios/`), and is named after its file.
#[test]
fn every_shipped_file_parses() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut n = 0;
    for dir in [root.join("scenarios"), root.join("../examples/scenarios")] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(
                    path.file_stem().unwrap().to_str().unwrap(),
                    s.name,
                    "{path:?}"
                );
                n += 1;
            }
        }
    }
    assert!(n >= PAPER_SCENARIOS.len() + 4);
}

fn constrained(surface: &str) -> String {
    PAPER_SCENARIOS[3]
        .1
        .split("[surface]")
        .next()
        .unwrap()
        .to_string()
        + "[surface]\n"
        + surface
        + "\n[initial]\nq = [0.0, 0.0]\n"
}

/// The surface kinds of today's files, planar and spatial spellings, parse to the tagged enum
/// with the same values.
#[test]
fn old_surface_spellings_parse() {
    let cases = [
        (
            "kind = \"line\"\nnormal = [0.0, 1.0]\noffset = 0.5",
            SurfaceSpec::Plane {
                normal: vec![0.0, 1.0],
                offset: 0.5,
                unilateral: false,
            },
        ),
        (
            "kind = \"plane\"\nnormal = [0.0, 1.0]",
            SurfaceSpec::Plane {
                normal: vec![0.0, 1.0],
                offset: 0.0,
                unilateral: false,
            },
        ),
        (
            "kind = \"circle\"\nradius = 0.6",
            SurfaceSpec::Sphere {
                center: None,
                radius: 0.6,
                unilateral: false,
            },
        ),
        (
            "kind = \"sphere\"\ncenter = [0.1, 0.0]\nradius = 0.6",
            SurfaceSpec::Sphere {
                center: Some(vec![0.1, 0.0]),
                radius: 0.6,
                unilateral: false,
            },
        ),
        (
            "kind = \"ellipse\"\ncenter = [0.0, 0.0]\nsemi_axes = [0.3, 0.6]",
            SurfaceSpec::Ellipsoid {
                center: Some(vec![0.0, 0.0]),
                semi_axes: vec![0.3, 0.6],
                unilateral: false,
            },
        ),
        (
            "kind = \"ellipsoid\"\nsemi_axes = [0.3, 0.6]",
            SurfaceSpec::Ellipsoid {
                center: None,
                semi_axes: vec![0.3, 0.6],
                unilateral: false,
            },
        ),
    ];
    for (text, want) in cases {
        let s = Scenario::from_toml(&constrained(text)).unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(s.surface, vec![want], "{text}");
    }
    // a field of another kind, or an unknown kind, is a parse error that names it
    let err = Scenario::from_toml(&constrained(
        "kind = \"circle\"\nradius = 0.6\nsemi_axes = [1.0, 1.0]",
    ))
    .unwrap_err();
    assert!(err.to_string().contains("semi_axes"), "{err}");
    let err = Scenario::from_toml(&constrained("kind = \"torus\"\nradius = 0.6")).unwrap_err();
    assert!(err.to_string().contains("torus"), "{err}");
    assert!(err.to_string().contains("ellipse"), "{err}");
}

/// `integrator = "dopri5"` and `"rk4"` parse as before; another name says which ones exist.
#[test]
fn integrator_names_parse_and_unknown_ones_say_how_to_fix() {
    let s = Scenario::from_toml(simulation_1()).unwrap();
    assert_eq!(s.simulation.integrator, Integrator::Dopri5);
    let rk4 = simulation_1().replace(
        "integrator = \"dopri5\"",
        "integrator = \"rk4\"\nstep = 1e-3",
    );
    let s = Scenario::from_toml(&rk4).unwrap();
    assert_eq!(s.simulation.integrator, Integrator::Rk4);
    let no_integrator = simulation_1().replace("integrator = \"dopri5\"\n", "");
    assert_eq!(
        Scenario::from_toml(&no_integrator)
            .unwrap()
            .simulation
            .integrator,
        Integrator::Dopri5
    );
    let bad = simulation_1().replace("integrator = \"dopri5\"", "integrator = \"Dopri5\"");
    let err = Scenario::from_toml(&bad).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("simulation.integrator") && msg.contains("\"rk4\""),
        "{msg}"
    );
}

/// A name that is not a plain file stem is a typed error naming the field, from the file and
/// from a scenario built in code.
#[test]
fn names_must_be_plain_file_stems() {
    let cases = [
        ("../../x", NameProblem::PathSeparator),
        ("runs/one", NameProblem::PathSeparator),
        ("a\\\\b", NameProblem::PathSeparator),
        ("..", NameProblem::Dots),
        (".", NameProblem::Dots),
        ("", NameProblem::Empty),
        ("a\\u0000b", NameProblem::Character),
        ("a\\nb", NameProblem::Character),
        ("red\\u001b[31m", NameProblem::Character),
        ("run_2.v3", NameProblem::Character),
        ("sweep", NameProblem::Reserved),
        ("summary", NameProblem::Reserved),
        ("shard-0", NameProblem::Reserved),
    ];
    for (name, problem) in cases {
        let text = simulation_1().replace("name = \"simulation-1\"", &format!("name = \"{name}\""));
        let err = Scenario::from_toml(&text).unwrap_err();
        match &err {
            ScenarioError::Name { problem: p, .. } => assert_eq!(*p, problem, "{name}"),
            other => panic!("{name}: {other:?}"),
        }
        assert!(err.to_string().contains("field `name`"), "{err}");
    }
    let mut s = Scenario::from_toml(simulation_1()).unwrap();
    s.name = "../escape".into();
    assert!(matches!(
        run(&s),
        Err(ScenarioError::Name {
            problem: NameProblem::PathSeparator,
            ..
        })
    ));
    let long = "x".repeat(101);
    let text = simulation_1().replace("name = \"simulation-1\"", &format!("name = \"{long}\""));
    let err = Scenario::from_toml(&text).unwrap_err();
    assert!(matches!(
        err,
        ScenarioError::Name {
            problem: NameProblem::TooLong,
            ..
        }
    ));
    // the message shows the name escaped and clipped, on one short line
    assert!(err.to_string().len() < 250, "{err}");
    let text = simulation_1().replace("name = \"simulation-1\"", "name = \"a\\nb\\u001b[31m\"");
    let msg = Scenario::from_toml(&text).unwrap_err().to_string();
    assert!(!msg.contains('\n') && !msg.contains('\u{1b}'), "{msg:?}");
    for ok in ["simulation-1", "run_2-v3", "x".repeat(100).as_str()] {
        let text = simulation_1().replace("name = \"simulation-1\"", &format!("name = \"{ok}\""));
        assert_eq!(Scenario::from_toml(&text).unwrap().name, ok);
    }
}

/// Errors keep the error that caused them.
#[test]
fn errors_keep_their_source() {
    let err = Scenario::from_file(std::path::Path::new("/nonexistent/run.toml")).unwrap_err();
    assert!(matches!(err, ScenarioError::Io { .. }));
    let io = err
        .source()
        .unwrap()
        .downcast_ref::<std::io::Error>()
        .unwrap();
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);

    let err = Scenario::from_toml("name = 1").unwrap_err();
    assert!(err.source().unwrap().is::<toml::de::Error>());

    let bad_gain = simulation_1().replace("k1 = 200.0", "k1 = -1.0");
    let err = run(&Scenario::from_toml(&bad_gain).unwrap()).unwrap_err();
    assert!(err.to_string().contains("controller.k1"), "{err}");
    assert!(
        err.source()
            .unwrap()
            .is::<covariant_control::ControlError>(),
        "{err:?}"
    );

    let urdf = "name = \"u\"\n[robot]\nkind = \"urdf\"\nurdf = \"/nonexistent/r.urdf\"\n\
                [controller]\nkind = \"regulator\"\nk1 = 1.0\nk = 1.0\n[target]\nx = [0.0, 0.0, 0.0]\n\
                [initial]\nq = [0.0]\n";
    let err = run(&Scenario::from_toml(urdf).unwrap()).unwrap_err();
    assert!(err.to_string().contains("robot.urdf"), "{err}");
    assert!(
        err.source()
            .unwrap()
            .is::<covariant_mechanics::MechanicsError>(),
        "{err:?}"
    );
}
