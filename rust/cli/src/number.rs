//! Numbers as a person reads them, whatever the scan's units: a scan in micrometres has a scale
//! to template metres of about 1e-6, which a fixed five decimals printed as 0.00000.

/// `value` with four significant digits: plainly between 0.001 and a million, in exponent
/// form outside.
pub fn significant(value: f64) -> String {
    let size = value.abs();
    if value == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    if !(1e-3..1e6).contains(&size) {
        return format!("{value:.3e}");
    }
    let decimals = (3 - size.log10().floor() as i32).max(0) as usize;
    format!("{value:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_significant_digits_at_every_size() {
        assert_eq!(significant(0.001_012_3), "0.001012");
        assert_eq!(significant(1.010_12), "1.010");
        assert_eq!(significant(1234.5678), "1235");
        assert_eq!(significant(9.217e-7), "9.217e-7");
        assert_eq!(significant(2.5e9), "2.500e9");
        assert_eq!(significant(0.0), "0");
    }
}
