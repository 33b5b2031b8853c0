//! Parsers of command-line values: comma-separated vectors and tool specifications.

use nalgebra::Vector3;

/// A comma-separated list of numbers on the command line (a newtype, so that clap takes the
/// list as one value).
#[derive(Clone, Debug, PartialEq)]
pub struct Numbers(pub Vec<f64>);

/// [`numbers`] as a clap value parser.
///
/// # Errors
/// As [`numbers`].
pub fn number_list(s: &str) -> Result<Numbers, String> {
    numbers(s).map(Numbers)
}

/// Parses comma-separated finite numbers (`"0.1,-2,3e-1"`); surrounding spaces are allowed and
/// the empty string is the empty vector.
///
/// # Errors
/// A message naming the first entry that is not a finite number.
pub fn numbers(s: &str) -> Result<Vec<f64>, String> {
    if s.trim().is_empty() {
        return Ok(Vec::new());
    }
    s.split(',')
        .map(|x| {
            let x = x.trim();
            match x.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(format!("`{x}` is not a finite number")),
                Err(_) => Err(format!("`{x}` is not a number")),
            }
        })
        .collect()
}

/// Parses exactly three comma-separated numbers. Used as a clap value parser.
///
/// # Errors
/// If an entry is not a finite number or there are not three.
pub fn vector3(s: &str) -> Result<Vector3<f64>, String> {
    let v = numbers(s)?;
    match v.as_slice() {
        [x, y, z] => Ok(Vector3::new(*x, *y, *z)),
        _ => Err(format!(
            "expected 3 comma-separated numbers, got {}",
            v.len()
        )),
    }
}

/// A tool point: a URDF link name and an optional offset in that link's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolSpec {
    /// The URDF link (moving, or merged into a moving link by fixed joints).
    pub link: String,
    /// Coordinates of the point in the link's frame (zero: the link frame's origin).
    pub offset: Vector3<f64>,
}

/// Parses `LINK` or `LINK@X,Y,Z`. Used as a clap value parser.
///
/// # Errors
/// For an empty link name or a malformed offset.
pub fn tool(s: &str) -> Result<ToolSpec, String> {
    let (link, offset) = match s.split_once('@') {
        Some((link, offset)) => (
            link,
            vector3(offset).map_err(|e| format!("tool offset: {e}"))?,
        ),
        None => (s, Vector3::zeros()),
    };
    let link = link.trim();
    if link.is_empty() {
        return Err("the tool needs a link name (LINK or LINK@X,Y,Z)".into());
    }
    Ok(ToolSpec {
        link: link.into(),
        offset,
    })
}

/// Checks that a state vector has `dof` entries.
///
/// # Errors
/// A message naming the option, e.g. `--q: expected 6 numbers (one per joint), got 5`.
pub fn check_len(option: &str, x: &[f64], dof: usize) -> Result<(), String> {
    if x.len() == dof {
        Ok(())
    } else {
        Err(format!(
            "{option}: expected {dof} numbers (one per joint), got {}",
            x.len()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_vectors_and_tools() {
        assert_eq!(numbers(" 1, -2.5 ,3e-1").unwrap(), vec![1.0, -2.5, 0.3]);
        assert_eq!(numbers("").unwrap(), Vec::<f64>::new());
        assert!(numbers("1,x").unwrap_err().contains("`x`"));
        assert!(numbers("1,nan").is_err());
        assert!(numbers("1,,2").is_err());
        assert_eq!(vector3("0,0,-9.81").unwrap(), Vector3::new(0.0, 0.0, -9.81));
        assert!(vector3("0,1").is_err());
        assert_eq!(
            tool("tip").unwrap(),
            ToolSpec {
                link: "tip".into(),
                offset: Vector3::zeros()
            }
        );
        assert_eq!(
            tool("link2@0.5,0,0").unwrap().offset,
            Vector3::new(0.5, 0.0, 0.0)
        );
        assert!(tool("@1,2,3").is_err());
        assert!(tool("link2@1,2").is_err());
        assert!(check_len("--q", &[1.0], 2).unwrap_err().contains("--q"));
    }
}
