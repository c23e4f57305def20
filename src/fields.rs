//! Fields of input files: the error that names a field, and the checks every
//! reader shares (finite numbers, signs, matrices given as lists of rows).
//!
//! The lowest layer of the crate: every stage that reads or validates a file
//! reports through [`FieldError`], so it depends on nothing else here.

use nalgebra::DMatrix;

/// A problem in an input file's content: the dotted field path and a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// Dotted path of the offending field, e.g. `structure.Bd` or `faults[2].sensor`.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl FieldError {
    /// A new error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// A sample time for messages: k·Δt computed in floating point prints as
/// 2.1599999999999997; rounded to the nanosecond it reads 2.16.
pub fn show_time(t: f64) -> f64 {
    (t * 1e9).round() / 1e9
}

/// A number for a message: as written for ordinary sizes, in scientific
/// notation when it would take dozens of digits (1e308, 1e-300).
pub fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Reject non-finite numbers, naming the field.
pub fn check_finite(field: &str, values: &[f64]) -> Result<(), FieldError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) if values.len() == 1 => Err(FieldError::new(
            field,
            format!("must be a finite number, got {}", num(values[i])),
        )),
        Some(i) => Err(FieldError::new(
            format!("{field}[{i}]"),
            format!("must be a finite number, got {}", num(values[i])),
        )),
    }
}

/// Reject negative (or non-finite) numbers, naming the field.
pub fn check_non_negative(field: &str, values: &[f64]) -> Result<(), FieldError> {
    check_finite(field, values)?;
    match values.iter().position(|v| *v < 0.0) {
        None => Ok(()),
        Some(i) => Err(FieldError::new(
            if values.len() == 1 {
                field.to_string()
            } else {
                format!("{field}[{i}]")
            },
            format!("must not be negative, got {}", num(values[i])),
        )),
    }
}

/// Turn a list of rows into a matrix of the expected shape.
///
/// `rows_role` / `cols_role` describe where the expected dimensions come from,
/// so that the message says why the shape is required.
pub fn matrix_from_rows(
    field: &str,
    rows: &[Vec<f64>],
    expected: (usize, Option<usize>),
    role: &str,
) -> Result<DMatrix<f64>, FieldError> {
    let nrows = rows.len();
    let ncols = rows.first().map_or(0, Vec::len);
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(FieldError::new(
            field,
            format!(
                "row {} has {} entries but row 1 has {ncols}: a matrix is a list of rows of equal length",
                i + 1,
                r.len()
            ),
        ));
    }
    let (er, ec) = expected;
    let shape_ok = nrows == er && ec.is_none_or(|c| c == ncols) && ncols > 0;
    if !shape_ok {
        let want = match ec {
            Some(c) => format!("{er}x{c}"),
            None if ncols > 0 => format!("{er}x{ncols}"),
            None => format!("{er}xk with k >= 1"),
        };
        return Err(FieldError::new(
            field,
            format!("has shape {nrows}x{ncols} but must be {want} ({role})"),
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().enumerate() {
            if !v.is_finite() {
                return Err(FieldError::new(
                    format!("{field}[{}][{}]", i + 1, j + 1),
                    format!("must be a finite number, got {v}"),
                ));
            }
        }
    }
    Ok(DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j]))
}

/// Reject a matrix whose squared entries overflow: the design squares them
/// (least squares, ranks), so ‖M‖²_F must be a finite number.
pub fn check_squares(field: &str, m: &DMatrix<f64>) -> Result<(), FieldError> {
    let sq = m.iter().map(|v| v * v).sum::<f64>();
    if sq.is_finite() {
        Ok(())
    } else {
        Err(FieldError::new(
            field,
            format!(
                "has entries too large to compute with (largest |entry| {:e}; their squares overflow)",
                m.amax()
            ),
        ))
    }
}

/// A setting's value by the name files give it (`fault_to_noise`,
/// `step_and_ramp`; `-` is taken for `_`). An unknown name is refused
/// with the known ones.
///
/// ```
/// use uio_fdi::detection::Hypotheses;
/// assert_eq!(uio_fdi::fields::named::<Hypotheses>("step-and-ramp"), Ok(Hypotheses::StepAndRamp));
/// assert!(uio_fdi::fields::named::<Hypotheses>("ramp").unwrap_err().contains("`step_and_ramp`"));
/// ```
pub fn named<T: serde::de::DeserializeOwned>(v: &str) -> Result<T, String> {
    serde_yaml::from_str(&v.replace('-', "_")).map_err(|e| {
        let e = e.to_string();
        e.split(" at line").next().unwrap_or(&e).to_string()
    })
}

/// `base` with `over` laid over it, as a file's section overrides the
/// defaults: maps merged key by key, any other value replaced. The result
/// is read back as a `T`, so an unknown key or a value of the wrong type
/// is refused (the message is serde's).
///
/// ```
/// use uio_fdi::detection::{TestKind, TestSettings};
/// let over = serde_yaml::from_str("{band: {window: 40}, glr: {reference: level}}").unwrap();
/// let t = uio_fdi::fields::overlay(&TestSettings::of(TestKind::Glr), over).unwrap();
/// assert_eq!((t.band.window, t.glr.reference.to_string().as_str()), (40, "level"));
/// assert!(uio_fdi::fields::overlay(&t, serde_yaml::from_str("{band: {windw: 4}}").unwrap()).is_err());
/// ```
pub fn overlay<T>(base: &T, over: serde_yaml::Value) -> Result<T, String>
where
    T: serde::Serialize + serde::de::DeserializeOwned,
{
    let base = serde_yaml::to_value(base).map_err(|e| e.to_string())?;
    serde_yaml::from_value(merged(base, over)).map_err(|e| e.to_string())
}

/// `base` with the entries of `over` laid over it, nested maps merged.
fn merged(base: serde_yaml::Value, over: serde_yaml::Value) -> serde_yaml::Value {
    use serde_yaml::Value;
    match (base, over) {
        (Value::Mapping(mut b), Value::Mapping(o)) => {
            for (k, v) in o {
                let next = match b.remove(&k) {
                    Some(old) => merged(old, v),
                    None => v,
                };
                b.insert(k, next);
            }
            Value::Mapping(b)
        }
        (_, o) => o,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ragged_matrix_is_rejected_with_row_number() {
        let rows = vec![vec![1.0, 0.0], vec![1.0]];
        let e = matrix_from_rows("structure.Bd", &rows, (2, None), "x").unwrap_err();
        assert_eq!(e.field, "structure.Bd");
        assert!(e.message.contains("row 2 has 1 entries"), "{e}");
    }

    #[test]
    fn wrong_shape_names_both_shapes() {
        let rows = vec![vec![1.0, 0.0]; 3];
        let e = matrix_from_rows("structure.Bd", &rows, (4, Some(2)), "n x j").unwrap_err();
        assert!(
            e.message.contains("3x2") && e.message.contains("4x2"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_entry_is_located() {
        let rows = vec![vec![1.0, f64::NAN], vec![0.0, 1.0]];
        let e = matrix_from_rows("structure.Df", &rows, (2, None), "x").unwrap_err();
        assert_eq!(e.field, "structure.Df[1][2]");
    }
}
