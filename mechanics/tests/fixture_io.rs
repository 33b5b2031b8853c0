//! Reading the Pinocchio reference fixtures (`tests/data/pinocchio`, see its README) and
//! comparing against them. Shared by the mechanics, control and app test binaries (included with
//! `#[path]`), so the fixtures and their readers have one home.
#![allow(dead_code)]

use serde_json::Value;
use std::path::PathBuf;

/// The directory of the Pinocchio reference fixtures, `mechanics/tests/data/pinocchio`, found from
/// the manifest directory of the crate whose tests include this module (mechanics itself, or a
/// sibling crate of the workspace: control and the app read the same fixtures).
pub fn data_dir() -> PathBuf {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let own = here.join("tests/data/pinocchio");
    if own.is_dir() {
        own
    } else {
        here.join("../mechanics/tests/data/pinocchio")
    }
}

/// The directory of the Pinocchio tree fixtures, `mechanics/tests/data/pinocchio-trees` (see its
/// README), beside [`data_dir`].
pub fn tree_dir() -> PathBuf {
    data_dir().join("../pinocchio-trees")
}

/// The text of a tree fixture file.
pub fn read_tree(name: &str) -> String {
    let path = tree_dir().join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// A parsed tree fixture JSON file.
pub fn json_tree(name: &str) -> Value {
    serde_json::from_str(&read_tree(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The text of a fixture file.
pub fn read(name: &str) -> String {
    let path = data_dir().join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// A parsed fixture JSON file.
pub fn json(name: &str) -> Value {
    serde_json::from_str(&read(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A JSON number.
pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// A JSON array of numbers.
pub fn vec1(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(num)
        .collect()
}

/// A JSON array of arrays of numbers (rows).
pub fn vec2(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(vec1)
        .collect()
}

/// A JSON rank-3 array.
pub fn vec3(v: &Value) -> Vec<Vec<Vec<f64>>> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(vec2)
        .collect()
}

/// The relative error of `got` against the reference `want` (flattened): the largest absolute
/// difference divided by the largest absolute reference entry (the absolute error if the
/// reference is all zero).
pub fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len(), "length mismatch");
    let diff = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let scale = want.iter().map(|x| x.abs()).fold(0.0, f64::max);
    assert!(diff.is_finite(), "non-finite values: {got:?}");
    if scale > 0.0 { diff / scale } else { diff }
}

/// Largest relative errors per quantity, for the test report.
#[derive(Default)]
pub struct Worst(pub Vec<(String, f64)>);

impl Worst {
    /// Records `err` for `what` (keeps the maximum) and fails above `tol`.
    pub fn check(&mut self, what: &str, context: &str, err: f64, tol: f64) {
        assert!(
            err <= tol,
            "{context}: {what} relative error {err:.3e} > {tol:.0e}"
        );
        match self.0.iter_mut().find(|(w, _)| w == what) {
            Some((_, e)) => *e = e.max(err),
            None => self.0.push((what.into(), err)),
        }
    }

    /// Prints the worst errors (visible with `--nocapture`).
    pub fn report(&self, robot: &str) {
        let parts: Vec<String> = self.0.iter().map(|(w, e)| format!("{w} {e:.1e}")).collect();
        println!("{robot}: max relative errors: {}", parts.join(", "));
    }
}
