//! Text form of numbers in CSV and XML files.

/// Shortest text that parses back to exactly the same `f64` (Rust's `Display`/`LowerExp`
/// both round-trip). Plain decimals for magnitudes in [1e-4, 1e15) — easy to read in a
/// spreadsheet — and scientific notation (`1.25e-7`) outside. Non-finite values print as
/// `NaN`, `inf`, `-inf`, which numpy, pandas and Rust's `f64::from_str` all accept.
pub fn format_f64(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "NaN".to_string()
        } else if v > 0.0 {
            "inf".to_string()
        } else {
            "-inf".to_string()
        };
    }
    let a = v.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_bit_for_bit() {
        let samples = [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            101325.0,
            1e-4,
            9.999e-5,
            1e15,
            -2.5e-300,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            std::f64::consts::PI * 1e7,
        ];
        for v in samples {
            let s = format_f64(v);
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v} printed as {s}");
        }
        assert_eq!(format_f64(101325.0), "101325");
        assert_eq!(format_f64(2.5e-7), "2.5e-7");
        assert!(format_f64(f64::NAN).parse::<f64>().unwrap().is_nan());
        assert_eq!(
            format_f64(f64::NEG_INFINITY).parse::<f64>().unwrap(),
            f64::NEG_INFINITY
        );
    }
}
