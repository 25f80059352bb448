//! One way to validate: [`Invalid`] names the field and the reason, and the helpers here build
//! it, so that every check of the schema and of the messages says the same thing the same way.
//!
//! A table checks its own fields and returns an [`Invalid`] whose field is relative to it
//! (`radius`); whoever holds the table puts it in place with [`Invalid::within`]
//! (`moving[2].radius`).

use map::ShapeDefect;

/// A value that is not acceptable: the field it is in and why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct Invalid {
    /// The field, e.g. `obstacles[2].points`.
    pub field: String,
    /// What is wrong with it.
    pub reason: String,
}

impl Invalid {
    /// `field` is wrong because of `reason`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Invalid {
        Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The same error, its field taken as a field of `parent` (`parent.field`, or
    /// `parent[i]` for an index).
    pub fn within(mut self, parent: &str) -> Invalid {
        self.field = if self.field.is_empty() {
            parent.to_owned()
        } else if self.field.starts_with('[') {
            format!("{parent}{}", self.field)
        } else {
            format!("{parent}.{}", self.field)
        };
        self
    }
}

impl From<ShapeDefect> for Invalid {
    fn from(d: ShapeDefect) -> Invalid {
        Invalid::new(d.field, d.reason)
    }
}

/// Fails with `reason` unless `ok`.
///
/// # Errors
/// [`Invalid`] for `field`.
pub fn ensure(ok: bool, field: &str, reason: impl FnOnce() -> String) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err(Invalid::new(field, reason()))
    }
}

/// Every element of `values` is a finite number.
///
/// # Errors
/// The first that is not, as [`Invalid`] for `field`.
pub fn finite(field: &str, values: &[f64]) -> Result<(), Invalid> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Invalid::new(
            field,
            format!("element {i} is {}, not a finite number", values[i]),
        )),
        None => Ok(()),
    }
}

/// `value` is a finite number > 0.
///
/// # Errors
/// [`Invalid`] for `field`.
pub fn positive(field: &str, value: f64) -> Result<(), Invalid> {
    ensure(value.is_finite() && value > 0.0, field, || {
        format!("must be a finite number > 0, got {value}")
    })
}

/// `value` is a finite number >= 0.
///
/// # Errors
/// [`Invalid`] for `field`.
pub fn non_negative(field: &str, value: f64) -> Result<(), Invalid> {
    ensure(value.is_finite() && value >= 0.0, field, || {
        format!("must be a finite number >= 0, got {value}")
    })
}

/// Every `(field, value)` is a finite number.
///
/// # Errors
/// The first that is not, as [`Invalid`] for its field.
pub fn all_finite<'a>(fields: impl IntoIterator<Item = (&'a str, f64)>) -> Result<(), Invalid> {
    for (field, value) in fields {
        ensure(value.is_finite(), field, || {
            format!("{value} is not a finite number")
        })?;
    }
    Ok(())
}

/// Checks each item with `check`, naming a failure `field[i]…`.
///
/// # Errors
/// The first item that fails.
pub fn each<'a, T>(
    field: &str,
    items: &'a [T],
    mut check: impl FnMut(&'a T) -> Result<(), Invalid>,
) -> Result<(), Invalid> {
    for (i, item) in items.iter().enumerate() {
        check(item).map_err(|e| e.within(&format!("{field}[{i}]")))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_nest() {
        let e = positive("radius", f64::NAN).unwrap_err();
        assert_eq!(e.field, "radius");
        assert_eq!(e.within("moving[2]").field, "moving[2].radius");
        let e = each("points", &[1.0, f64::INFINITY], |v| finite("", &[*v])).unwrap_err();
        assert_eq!(e.field, "points[1]");
        assert_eq!(e.within("robots").field, "robots.points[1]");
        assert!(non_negative("x", 0.0).is_ok());
        assert!(
            finite("bounds", &[0.0, f64::NAN])
                .unwrap_err()
                .to_string()
                .contains("element 1")
        );
    }
}
