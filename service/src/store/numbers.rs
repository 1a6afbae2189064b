//! Vectors and matrices kept as text: numbers separated by spaces, each printed so that it
//! reads back to the same f64 (`{:e}` is shortest round-trip), one format for every table.

pub fn format(values: &[f64]) -> String {
    values
        .iter()
        .map(|value| format!("{value:e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `count` finite numbers back from `text`, or why not, naming `what` they are.
pub fn parse(text: &str, count: usize, what: &str) -> Result<Vec<f64>, String> {
    let values: Vec<f64> = text
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|error| format!("the {what}: {error}"))?;
    if values.len() != count || values.iter().any(|value| !value.is_finite()) {
        return Err(format!(
            "the {what} is not {count} finite numbers (it has {})",
            values.len()
        ));
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    #[test]
    fn numbers_read_back_exactly_and_wrong_counts_are_named() {
        let values = [0.1, -3.5e-9, 1.0 / 3.0, 42.0];
        assert_eq!(
            super::parse(&super::format(&values), 4, "x"),
            Ok(values.to_vec())
        );
        let error = super::parse("1 2", 3, "covariance").unwrap_err();
        assert!(
            error.contains("covariance") && error.contains("3"),
            "{error}"
        );
        assert!(super::parse("1 NaN 2", 3, "axes").is_err());
        assert!(super::parse("1 x 2", 3, "axes").is_err());
    }
}
