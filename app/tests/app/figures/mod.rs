//! Tests of the figure module: every figure on synthetic data, and the error cases.
//!
//! Files go to a fresh directory under the system temp dir, removed after a passing test
//! unless `COVARIANT_KEEP_FIGURES` is set (then the directory is printed, to look at them).

use covariant_app::figures::{
    EquilibriumMark, FigureError, MAX_ANIMATION_FRAMES, RGBColor, arm_animation, arm_snapshots,
    basin_map, flat_torus, time_series, torus_donut,
};
use covariant_control::equilibria::Kind;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

mod geometry;

/// A fresh directory for one test.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!(
            "covariant-figures-{}-{n}-{name}",
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    fn path(&self, stem: &str) -> PathBuf {
        self.0.join(stem)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if std::env::var_os("COVARIANT_KEEP_FIGURES").is_some() {
            eprintln!("figures kept in {}", self.0.display());
        } else if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// The SVG exists, looks like an SVG document and contains every `needle`.
fn check_svg(stem: &Path, needles: &[&str]) {
    let path = with_ext(stem, "svg");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(!text.is_empty(), "{} is empty", path.display());
    let trimmed = text.trim();
    assert!(
        trimmed.starts_with("<svg") || trimmed.starts_with("<?xml"),
        "{} does not start like an SVG",
        path.display()
    );
    assert!(
        trimmed.ends_with("</svg>"),
        "{} is not closed",
        path.display()
    );
    assert_eq!(
        text.matches('<').count(),
        text.matches('>').count(),
        "unbalanced tags in {}",
        path.display()
    );
    for needle in needles {
        assert!(
            text.contains(needle),
            "{} does not contain {needle:?}",
            path.display()
        );
    }
}

fn check_png(stem: &Path) {
    let path = with_ext(stem, "png");
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 1000, "{} is too small", path.display());
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
}

fn check_gif(stem: &Path) -> Vec<u8> {
    let path = with_ext(stem, "gif");
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() > 1000, "{} is too small", path.display());
    assert_eq!(&bytes[..6], b"GIF89a", "{} is not a GIF89a", path.display());
    bytes
}

fn assert_nothing_written(stem: &Path) {
    for ext in ["svg", "png", "gif"] {
        assert!(!with_ext(stem, ext).exists(), "a .{ext} file was written");
    }
}

// ---------------------------------------------------------------------------------------------
// Synthetic two-link arm

const L1: f64 = 1.0;
const L2: f64 = 0.8;

/// Base, elbow and tool of the planar two-link arm.
fn forward(q: [f64; 2]) -> Vec<[f64; 2]> {
    let elbow = [L1 * q[0].cos(), L1 * q[0].sin()];
    let tool = [
        elbow[0] + L2 * (q[0] + q[1]).cos(),
        elbow[1] + L2 * (q[0] + q[1]).sin(),
    ];
    vec![[0.0, 0.0], elbow, tool]
}

/// A smooth joint motion with a decaying oscillation, sampled at `n` instants over 4 s.
fn joint_motion(n: usize) -> (Vec<f64>, Vec<[f64; 2]>) {
    let q0 = [-0.4, 2.2];
    let q1 = [0.9, 0.7];
    let t: Vec<f64> = (0..n).map(|k| 4.0 * k as f64 / (n - 1) as f64).collect();
    let q = t
        .iter()
        .map(|&t| {
            let s = 1.0 - (-1.5 * t).exp() * (1.0 + 1.5 * t);
            let wobble = 0.15 * (-t).exp() * (6.0 * t).sin();
            [
                q0[0] + (q1[0] - q0[0]) * s + wobble,
                q0[1] + (q1[1] - q0[1]) * s - wobble,
            ]
        })
        .collect();
    (t, q)
}

/// An ellipse through the final tool position: the constraint surface.
fn ellipse() -> Vec<[f64; 2]> {
    let centre = [0.9, 0.8];
    (0..=120)
        .map(|k| {
            let a = 2.0 * PI * f64::from(k) / 120.0;
            [centre[0] + 0.5 * a.cos(), centre[1] + 0.3 * a.sin()]
        })
        .collect()
}

fn mark(at: [f64; 2], kind: Kind, spurious: bool) -> EquilibriumMark {
    EquilibriumMark { at, kind, spurious }
}

fn equilibria() -> Vec<EquilibriumMark> {
    vec![
        mark([0.0, 0.0], Kind::Minimum, false),
        mark([PI, 0.0], Kind::Saddle(1), false),
        mark([0.0, PI], Kind::Saddle(1), false),
        mark([PI, PI], Kind::Maximum, false),
        mark([1.2, -2.0], Kind::Saddle(1), true),
    ]
}

/// A joint path that wraps across both edges of the square.
fn wrapping_path() -> Vec<[f64; 2]> {
    (0..=400)
        .map(|k| {
            let s = f64::from(k) / 400.0;
            [2.2 + 2.4 * s + 0.3 * (8.0 * s).sin(), -2.0 - 2.0 * s]
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Figures

#[test]
fn arm_snapshots_writes_svg_and_png() {
    let dir = TempDir::new("arm");
    let (t, q) = joint_motion(401);
    let tool_path: Vec<[f64; 2]> = q.iter().map(|&q| forward(q)[2]).collect();
    let picks = [0, 40, 80, 140, 220, 400];
    let snapshots: Vec<Vec<[f64; 2]>> = picks.iter().map(|&k| forward(q[k])).collect();
    let times: Vec<f64> = picks.iter().map(|&k| t[k]).collect();
    let surface = ellipse();
    let target = tool_path[400];
    let out = dir.path("arm");
    arm_snapshots(
        &out,
        "Two-link arm: regulation onto the ellipse",
        &snapshots,
        &times,
        &tool_path,
        target,
        Some(&surface),
        2.0,
    )
    .unwrap();
    check_svg(
        &out,
        &[
            "Two-link arm: regulation onto the ellipse",
            "x [m]",
            "y [m]",
            "tool path",
            "target",
            "t = 4.00 s",
        ],
    );
    check_png(&out);
}

#[test]
fn arm_snapshots_with_many_snapshots_and_no_surface() {
    let dir = TempDir::new("arm-many");
    let (t, q) = joint_motion(61);
    let snapshots: Vec<Vec<[f64; 2]>> = q.iter().map(|&q| forward(q)).collect();
    let out = dir.path("nested/arm-many.v2");
    arm_snapshots(
        &out,
        "Many snapshots",
        &snapshots,
        &t,
        &[],
        [1.0, 1.0],
        None,
        2.0,
    )
    .unwrap();
    check_svg(&out, &["Many snapshots", "61 snapshots"]);
    check_png(&out);
}

#[test]
fn arm_animation_writes_gif() {
    let dir = TempDir::new("anim");
    let (_, q) = joint_motion(241);
    let tool_path: Vec<[f64; 2]> = q.iter().map(|&q| forward(q)[2]).collect();
    let frames: Vec<Vec<[f64; 2]>> = q.iter().step_by(6).map(|&q| forward(q)).collect();
    let surface = ellipse();
    let out = dir.path("arm");
    arm_animation(
        &out,
        &frames,
        &tool_path,
        tool_path[240],
        Some(&surface),
        2.0,
        50,
    )
    .unwrap();
    let bytes = check_gif(&out);
    // One image descriptor per frame.
    let frames_written = bytes.windows(2).filter(|w| w == &[0x21, 0xF9]).count();
    assert!(frames_written >= frames.len());
}

#[test]
fn torus_donut_writes_svg_and_png() {
    let dir = TempDir::new("donut");
    let (_, q) = joint_motion(801);
    let out = dir.path("donut");
    torus_donut(&out, "Trajectory on the torus", &q, &equilibria(), 2.0, 0.8).unwrap();
    check_svg(
        &out,
        &[
            "Trajectory on the torus",
            "trajectory",
            "saddle",
            "spurious",
        ],
    );
    check_png(&out);
}

#[test]
fn torus_donut_wrapping_path() {
    let dir = TempDir::new("donut-wrap");
    let out = dir.path("donut");
    torus_donut(
        &out,
        "Wrapping path",
        &wrapping_path(),
        &equilibria(),
        2.0,
        0.8,
    )
    .unwrap();
    check_svg(&out, &["Wrapping path"]);
    check_png(&out);
}

#[test]
fn flat_torus_writes_svg_and_png() {
    let dir = TempDir::new("flat");
    let out = dir.path("flat");
    flat_torus(&out, "Flat torus", &wrapping_path(), &equilibria()).unwrap();
    check_svg(
        &out,
        &[
            "Flat torus",
            "θ₁ [rad]",
            "θ₂ [rad]",
            "min",
            "saddle",
            "max",
            "spurious",
            "singular",
            "π/2",
        ],
    );
    check_png(&out);
}

#[test]
fn flat_torus_does_not_draw_across_the_square() {
    // A path straddling the θ₁ = ±π edge: every polyline in the SVG stays on one side.
    let dir = TempDir::new("flat-edge");
    let path: Vec<[f64; 2]> = (0..=50)
        .map(|k| [PI - 0.5 + f64::from(k) * 0.02, 0.5])
        .collect();
    let out = dir.path("edge");
    flat_torus(&out, "Edge", &path, &[]).unwrap();
    let svg = std::fs::read_to_string(with_ext(&out, "svg")).unwrap();
    // The trajectory colour (#1F77B4) polylines: no segment may span more than half the plot.
    for line in svg
        .lines()
        .filter(|l| l.contains("polyline") && l.contains("#1F77B4"))
    {
        let Some(start) = line.find("points=\"") else {
            continue;
        };
        let pts: Vec<i32> = line[start + 8..]
            .split(['"', ' ', ','])
            .take_while(|s| !s.is_empty() && !s.contains('='))
            .filter_map(|s| s.parse().ok())
            .collect();
        for w in pts.chunks(2).collect::<Vec<_>>().windows(2) {
            if let ([x0, _], [x1, _]) = (w[0], w[1]) {
                assert!((x1 - x0).abs() < 200, "segment across the square: {line}");
            }
        }
    }
}

#[test]
fn time_series_linear_and_log() {
    let dir = TempDir::new("series");
    let t: Vec<f64> = (0..=500).map(|k| f64::from(k) * 0.01).collect();
    let v: Vec<f64> = t
        .iter()
        .map(|&t| {
            let x = (-2.0 * t).exp() * (1.0 + 0.3 * (5.0 * t).cos());
            if t > 4.5 { 0.0 } else { x * x }
        })
        .collect();
    let e: Vec<f64> = t.iter().map(|&t| 0.5 * (-t).exp() + 0.1).collect();
    let series = [("V", v.as_slice()), ("E", e.as_slice())];

    let out = dir.path("energy-log");
    time_series(
        &out,
        "Lyapunov function and energy",
        &t,
        &series,
        "V, E [J]",
        true,
    )
    .unwrap();
    check_svg(
        &out,
        &["Lyapunov function and energy", "t [s]", "V, E [J]", "10⁻"],
    );
    check_png(&out);

    let out = dir.path("energy-lin");
    time_series(&out, "Linear axis", &t, &series, "V, E [J]", false).unwrap();
    check_svg(&out, &["Linear axis", "t [s]", "V, E [J]"]);
    check_png(&out);

    // A constant series (degenerate range) still draws.
    let flat = vec![2.0; t.len()];
    let out = dir.path("flat");
    time_series(&out, "Constant", &t, &[("c", &flat)], "c [1]", false).unwrap();
    time_series(&out, "Constant", &t, &[("c", &flat)], "c [1]", true).unwrap();
    check_png(&out);
}

fn basin_labels(n: usize) -> Vec<Vec<u8>> {
    (0..n)
        .map(|r| {
            let t2 = -PI + (r as f64 + 0.5) * 2.0 * PI / n as f64;
            (0..n)
                .map(|c| {
                    let t1 = -PI + (c as f64 + 0.5) * 2.0 * PI / n as f64;
                    if t1.cos() + t2.cos() > 0.4 {
                        0
                    } else if (t1 - t2).sin() > 0.0 {
                        1
                    } else {
                        2
                    }
                })
                .collect()
        })
        .collect()
}

fn basin_classes() -> Vec<(&'static str, RGBColor)> {
    vec![
        ("min", RGBColor(166, 206, 227)),
        ("spurious A", RGBColor(251, 154, 153)),
        ("spurious B", RGBColor(253, 191, 111)),
    ]
}

#[test]
fn basin_map_writes_svg_and_png() {
    let dir = TempDir::new("basin");
    let out = dir.path("basin");
    basin_map(
        &out,
        "Basins of attraction",
        &basin_labels(120),
        &basin_classes(),
        true,
    )
    .unwrap();
    check_svg(
        &out,
        &[
            "Basins of attraction",
            "θ₁ [rad]",
            "θ₂ [rad]",
            "min",
            "spurious A",
            "singular",
        ],
    );
    check_png(&out);
    // Runs of equal labels are merged: far fewer rectangles than cells.
    let svg = std::fs::read_to_string(with_ext(&out, "svg")).unwrap();
    assert!(svg.matches("<rect").count() < 120 * 120 / 4);

    let out = dir.path("basin-plain");
    basin_map(
        &out,
        "No overlay",
        &basin_labels(7),
        &basin_classes(),
        false,
    )
    .unwrap();
    check_png(&out);
}

// ---------------------------------------------------------------------------------------------
// Errors

#[test]
fn arm_errors() {
    let dir = TempDir::new("arm-err");
    let out = dir.path("bad");
    let arm = forward([0.3, 0.4]);
    let snap = vec![arm.clone()];
    let err = arm_snapshots(&out, "t", &[], &[], &[], [0.0, 0.0], None, 1.0).unwrap_err();
    assert!(
        matches!(err, FigureError::Empty { what: "snapshots" }),
        "{err}"
    );
    let err = arm_snapshots(&out, "t", &snap, &[0.0, 1.0], &[], [0.0, 0.0], None, 1.0).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::LengthMismatch {
                expected: 1,
                found: 2,
                ..
            }
        ),
        "{err}"
    );
    let err = arm_snapshots(
        &out,
        "t",
        &[vec![[0.0, 0.0]]],
        &[0.0],
        &[],
        [0.0, 0.0],
        None,
        1.0,
    )
    .unwrap_err();
    assert!(matches!(err, FigureError::TooFew { min: 2, .. }), "{err}");
    let path = [[0.0, 0.0], [f64::NAN, 1.0]];
    let err = arm_snapshots(&out, "t", &snap, &[0.0], &path, [0.0, 0.0], None, 1.0).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::NonFinite {
                what: "tool_path",
                index: 1
            }
        ),
        "{err}"
    );
    let err = arm_snapshots(
        &out,
        "t",
        &snap,
        &[f64::INFINITY],
        &[],
        [0.0, 0.0],
        None,
        1.0,
    )
    .unwrap_err();
    assert!(matches!(err, FigureError::NonFinite { .. }), "{err}");
    let err = arm_snapshots(&out, "t", &snap, &[0.0], &[], [0.0, f64::NAN], None, 1.0).unwrap_err();
    assert!(
        matches!(err, FigureError::NonFinite { what: "target", .. }),
        "{err}"
    );
    let err = arm_snapshots(&out, "t", &snap, &[0.0], &[], [0.0, 0.0], None, 0.0).unwrap_err();
    assert!(
        matches!(err, FigureError::InvalidParameter { what: "extent", .. }),
        "{err}"
    );
    let err = arm_snapshots(
        &out,
        "t",
        &snap,
        &[0.0],
        &[],
        [0.0, 0.0],
        Some(&[][..]),
        1.0,
    )
    .unwrap_err();
    assert!(
        matches!(err, FigureError::Empty { what: "surface" }),
        "{err}"
    );
    let err = arm_snapshots(
        Path::new(""),
        "t",
        &snap,
        &[0.0],
        &[],
        [0.0, 0.0],
        None,
        1.0,
    )
    .unwrap_err();
    assert!(
        matches!(err, FigureError::InvalidParameter { what: "out", .. }),
        "{err}"
    );
    assert_nothing_written(&out);
}

#[test]
fn animation_errors() {
    let dir = TempDir::new("anim-err");
    let out = dir.path("bad");
    let arm = forward([0.3, 0.4]);
    let err = arm_animation(&out, &[], &[], [0.0, 0.0], None, 1.0, 50).unwrap_err();
    assert!(matches!(err, FigureError::Empty { .. }), "{err}");
    let many = vec![arm.clone(); MAX_ANIMATION_FRAMES + 1];
    let err = arm_animation(&out, &many, &[], [0.0, 0.0], None, 1.0, 50).unwrap_err();
    assert!(matches!(err, FigureError::TooManyFrames { .. }), "{err}");
    let err = arm_animation(
        &out,
        std::slice::from_ref(&arm),
        &[],
        [0.0, 0.0],
        None,
        1.0,
        0,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::InvalidParameter {
                what: "frame_delay_ms",
                ..
            }
        ),
        "{err}"
    );
    let bad = vec![[0.0, 0.0], [f64::NAN, 0.0]];
    let err = arm_animation(&out, &[bad], &[], [0.0, 0.0], None, 1.0, 50).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::NonFinite {
                what: "snapshots",
                index: 0
            }
        ),
        "{err}"
    );
    let err = arm_animation(&out, &[arm], &[], [0.0, 0.0], None, f64::NAN, 50).unwrap_err();
    assert!(matches!(err, FigureError::InvalidParameter { .. }), "{err}");
    assert_nothing_written(&out);
}

#[test]
fn torus_errors() {
    let dir = TempDir::new("torus-err");
    let out = dir.path("bad");
    let eq = equilibria();
    let err = flat_torus(&out, "t", &[], &eq).unwrap_err();
    assert!(
        matches!(err, FigureError::Empty { what: "angle_path" }),
        "{err}"
    );
    let err = flat_torus(&out, "t", &[[0.0, 0.0], [0.0, f64::NAN]], &eq).unwrap_err();
    assert!(
        matches!(err, FigureError::NonFinite { index: 1, .. }),
        "{err}"
    );
    let bad_eq = vec![mark([f64::INFINITY, 0.0], Kind::Minimum, false)];
    let err = flat_torus(&out, "t", &[[0.0, 0.0]], &bad_eq).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::NonFinite {
                what: "equilibria",
                ..
            }
        ),
        "{err}"
    );
    let err = torus_donut(&out, "t", &[], &eq, 2.0, 1.0).unwrap_err();
    assert!(matches!(err, FigureError::Empty { .. }), "{err}");
    let err = torus_donut(&out, "t", &[[0.0, 0.0]], &eq, 1.0, 1.0).unwrap_err();
    assert!(
        matches!(err, FigureError::InvalidParameter { what: "minor", .. }),
        "{err}"
    );
    let err = torus_donut(&out, "t", &[[0.0, 0.0]], &eq, -1.0, 0.5).unwrap_err();
    assert!(
        matches!(err, FigureError::InvalidParameter { what: "major", .. }),
        "{err}"
    );
    let err = torus_donut(&out, "t", &[[f64::NAN, 0.0]], &eq, 2.0, 0.5).unwrap_err();
    assert!(matches!(err, FigureError::NonFinite { .. }), "{err}");
    assert_nothing_written(&out);
}

#[test]
fn series_errors() {
    let dir = TempDir::new("series-err");
    let out = dir.path("bad");
    let t = [0.0, 1.0, 2.0];
    let v = [1.0, 2.0, 3.0];
    let err = time_series(&out, "t", &t, &[], "y", false).unwrap_err();
    assert!(
        matches!(err, FigureError::Empty { what: "series" }),
        "{err}"
    );
    let err = time_series(&out, "t", &[], &[("v", &v)], "y", false).unwrap_err();
    assert!(matches!(err, FigureError::Empty { what: "t" }), "{err}");
    let err = time_series(&out, "t", &[0.0], &[("v", &v[..1])], "y", false).unwrap_err();
    assert!(matches!(err, FigureError::TooFew { .. }), "{err}");
    let err = time_series(&out, "t", &t, &[("v", &v[..2])], "y", true).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::LengthMismatch {
                expected: 3,
                found: 2,
                ..
            }
        ),
        "{err}"
    );
    let err = time_series(&out, "t", &t, &[("v", &[1.0, f64::NAN, 0.0])], "y", true).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::NonFinite {
                what: "series",
                index: 1
            }
        ),
        "{err}"
    );
    let err = time_series(
        &out,
        "t",
        &[0.0, f64::INFINITY, 1.0],
        &[("v", &v)],
        "y",
        false,
    )
    .unwrap_err();
    assert!(
        matches!(err, FigureError::NonFinite { what: "t", .. }),
        "{err}"
    );
    let huge = [f64::MAX, 0.0, -f64::MAX];
    let err = time_series(&out, "t", &t, &[("v", &huge)], "y", false).unwrap_err();
    assert!(
        matches!(err, FigureError::InvalidParameter { what: "series", .. }),
        "{err}"
    );
    assert_nothing_written(&out);
}

#[test]
fn basin_errors() {
    let dir = TempDir::new("basin-err");
    let out = dir.path("bad");
    let classes = basin_classes();
    let err = basin_map(&out, "t", &[], &classes, true).unwrap_err();
    assert!(
        matches!(err, FigureError::Empty { what: "labels" }),
        "{err}"
    );
    let err = basin_map(&out, "t", &[vec![]], &classes, true).unwrap_err();
    assert!(matches!(err, FigureError::Empty { .. }), "{err}");
    let err = basin_map(&out, "t", &[vec![0, 1]], &[], true).unwrap_err();
    assert!(
        matches!(err, FigureError::Empty { what: "classes" }),
        "{err}"
    );
    let err = basin_map(&out, "t", &[vec![0, 1], vec![2]], &classes, true).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::LengthMismatch {
                expected: 2,
                found: 1,
                ..
            }
        ),
        "{err}"
    );
    let err = basin_map(&out, "t", &[vec![0, 1], vec![2, 3]], &classes, true).unwrap_err();
    assert!(
        matches!(
            err,
            FigureError::UnknownClass {
                label: 3,
                row: 1,
                col: 1,
                classes: 3
            }
        ),
        "{err}"
    );
    assert_nothing_written(&out);
}

#[test]
fn errors_display_and_source() {
    let err = FigureError::LengthMismatch {
        what: "series",
        expected: 3,
        found: 2,
    };
    assert_eq!(err.to_string(), "series must have 3 entries, got 2");
    let io = FigureError::Io {
        path: PathBuf::from("/x"),
        source: std::io::Error::other("disk full"),
    };
    assert!(io.to_string().contains("disk full"));
    assert!(std::error::Error::source(&io).is_some());
    assert!(std::error::Error::source(&err).is_none());
}

#[test]
fn unwritable_destination_is_an_error() {
    // A regular file where a directory is expected.
    let dir = TempDir::new("unwritable");
    let blocker = dir.path("file");
    std::fs::write(&blocker, b"x").unwrap();
    let out = blocker.join("figure");
    let err = flat_torus(&out, "t", &[[0.0, 0.0], [0.1, 0.1]], &[]).unwrap_err();
    assert!(matches!(err, FigureError::Io { .. }), "{err}");
}
