//! Axis ranges, tick positions and tick labels.
//!
//! Linear axes get "nice" steps 1·10ᵏ, 2·10ᵏ or 5·10ᵏ; logarithmic axes get decades
//! (every k-th decade when the range spans many), with 2 and 5 added when less than two
//! decades are visible.

/// One tick: position in data units and its label (empty for a minor tick).
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    pub value: f64,
    pub label: String,
    pub major: bool,
}

/// Data range → padded axis range. `log`: the range is in log10 units already.
/// A zero-width range is widened so that the single value sits in the middle.
pub fn padded_range(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (lo, hi);
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(hi.abs()).max(1e-300) {
        let half = if log {
            0.5
        } else if lo == 0.0 {
            1.0
        } else {
            0.1 * lo.abs()
        };
        lo -= half;
        hi += half;
        return (lo, hi);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

/// Nice linear ticks in [lo, hi], about `target` of them.
pub fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<Tick> {
    let step = nice_step((hi - lo) / target.max(1) as f64);
    if !(step.is_finite() && step > 0.0) {
        return Vec::new();
    }
    let first = (lo / step - 1e-9).ceil();
    let last = (hi / step + 1e-9).floor();
    if !(first.is_finite() && last.is_finite()) || last - first > 1000.0 {
        return Vec::new();
    }
    let values: Vec<f64> = (0..=(last - first) as i64)
        .map(|i| {
            let v = (first + i as f64) * step;
            if v.abs() < step * 1e-9 {
                0.0
            } else {
                v
            }
        })
        .collect();
    let labels = linear_labels(&values, step);
    values
        .into_iter()
        .zip(labels)
        .map(|(value, label)| Tick {
            value,
            label,
            major: true,
        })
        .collect()
}

/// 1, 2 or 5 times a power of ten, the smallest ≥ `raw`.
pub fn nice_step(raw: f64) -> f64 {
    if !(raw.is_finite() && raw > 0.0) {
        return f64::NAN;
    }
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let m = if norm <= 1.0 + 1e-9 {
        1.0
    } else if norm <= 2.0 + 1e-9 {
        2.0
    } else if norm <= 5.0 + 1e-9 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Labels with as many decimals as the step needs; scientific (`1.5e5`) for large or tiny
/// magnitudes so that labels stay short.
fn linear_labels(values: &[f64], step: f64) -> Vec<String> {
    let max = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if max >= 1e6 || (max < 1e-3 && max > 0.0) {
        let e = max.log10().floor() as i32;
        let scale = 10f64.powi(e);
        let decimals = decimals_for(step / scale);
        return values
            .iter()
            .map(|&v| {
                if v == 0.0 {
                    "0".to_string()
                } else {
                    format!("{}e{e}", trim(&format!("{:.*}", decimals, v / scale)))
                }
            })
            .collect();
    }
    let decimals = decimals_for(step);
    values
        .iter()
        .map(|&v| format!("{:.*}", decimals, v))
        .collect()
}

fn decimals_for(step: f64) -> usize {
    let mut d = 0;
    while d < 12 && (step * 10f64.powi(d as i32)).fract().abs() > 1e-6 {
        let scaled = step * 10f64.powi(d as i32);
        if (scaled - scaled.round()).abs() < 1e-6 * scaled.abs().max(1.0) {
            break;
        }
        d += 1;
    }
    d
}

fn trim(s: &str) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s.to_string()
    }
}

/// Label of a value on a log axis: plain for 0.01 ≤ v < 10⁴, else `m e k` (`1e-3`, `2e5`).
pub fn log_label(v: f64) -> String {
    let k = v.log10().floor() as i32;
    let m = (v / 10f64.powi(k) * 1e6).round() / 1e6;
    let (m, k) = if m >= 10.0 {
        (m / 10.0, k + 1)
    } else if m < 1.0 {
        (m * 10.0, k - 1)
    } else {
        (m, k)
    };
    if (-2..=3).contains(&k) {
        trim(&format!("{:.*}", (-k).max(0) as usize + 1, v))
    } else {
        format!("{}e{k}", trim(&format!("{m:.3}")))
    }
}

/// Ticks of a log axis whose range is [lo, hi] in log10 units.
pub fn log_ticks(lo: f64, hi: f64, target: usize) -> Vec<Tick> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo || hi - lo > 700.0 {
        return Vec::new();
    }
    let span = hi - lo;
    let stride = ((span / target.max(1) as f64).ceil() as i64).max(1);
    let (k0, k1) = (lo.ceil() as i64, hi.floor() as i64);
    let mut ticks = Vec::new();
    let decades: Vec<i64> = (k0..=k1).filter(|k| k.rem_euclid(stride) == 0).collect();
    let sub: &[f64] = if decades.len() >= 3 {
        &[]
    } else if span > 0.6 {
        &[2.0, 5.0]
    } else {
        &[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    };
    for k in (lo.floor() as i64)..=(hi.ceil() as i64) {
        for d in 1..=9 {
            let lv = k as f64 + (d as f64).log10();
            if lv < lo || lv > hi {
                continue;
            }
            let v = 10f64.powf(lv);
            let major = (d == 1 && k.rem_euclid(stride) == 0) || sub.contains(&(d as f64));
            if major {
                ticks.push(Tick {
                    value: v,
                    label: log_label(v),
                    major: true,
                });
            } else if stride == 1 && span < 8.0 {
                ticks.push(Tick {
                    value: v,
                    label: String::new(),
                    major: false,
                });
            }
        }
    }
    if ticks.iter().filter(|t| t.major).count() < 2 {
        // Less than a decade visible with no round values inside: label linear nice values.
        let lin = linear_ticks(10f64.powf(lo), 10f64.powf(hi), 4);
        return lin.into_iter().filter(|t| t.value > 0.0).collect();
    }
    ticks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(t: &[Tick]) -> Vec<&str> {
        t.iter()
            .filter(|t| t.major)
            .map(|t| t.label.as_str())
            .collect()
    }

    #[test]
    fn linear_ticks_are_1_2_5_steps_with_matching_labels() {
        assert_eq!(
            labels(&linear_ticks(0.0, 1.0, 5)),
            ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]
        );
        assert_eq!(
            labels(&linear_ticks(-3.0, 7.0, 5)),
            ["-2", "0", "2", "4", "6"]
        );
        assert_eq!(
            labels(&linear_ticks(1e6, 3e6, 4)),
            ["1e6", "1.5e6", "2e6", "2.5e6", "3e6"]
        );
        assert_eq!(
            labels(&linear_ticks(0.0, 3e-4, 3)),
            ["0", "1e-4", "2e-4", "3e-4"]
        );
        assert_eq!(
            labels(&linear_ticks(5e4, 1e5, 3)),
            ["60000", "80000", "100000"]
        );
        assert_eq!(nice_step(0.3), 0.5);
        assert_eq!(nice_step(7.0), 10.0);
        assert!(linear_ticks(1.0, 1.0, 5).len() <= 1);
    }

    #[test]
    fn log_ticks_are_decades_labelled_like_1e_minus_3() {
        let t = log_ticks(-4.0, 2.0, 8);
        assert_eq!(
            labels(&t),
            ["1e-4", "1e-3", "0.01", "0.1", "1", "10", "100"]
        );
        assert!(t.iter().any(|t| !t.major), "minor ticks at 2…9");
        let t = log_ticks(-12.0, 12.0, 8);
        assert_eq!(
            labels(&t),
            ["1e-12", "1e-9", "1e-6", "1e-3", "1", "1000", "1e6", "1e9", "1e12"]
        );
        // Within one decade: 2 and 5 get labels.
        assert_eq!(labels(&log_ticks(0.1, 0.9, 8)), ["2", "5"]);
        assert_eq!(labels(&log_ticks(0.1, 0.5, 8)), ["2", "3"]);
        assert_eq!(log_label(1e-3), "1e-3");
        assert_eq!(log_label(0.02), "0.02");
        assert_eq!(log_label(1000.0), "1000");
        assert_eq!(log_label(1e-5), "1e-5");
        assert_eq!(log_label(2e5), "2e5");
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        assert_eq!(padded_range(5.0, 5.0, false), (4.5, 5.5));
        assert_eq!(padded_range(0.0, 0.0, false), (-1.0, 1.0));
        assert_eq!(padded_range(-3.0, -3.0, true), (-3.5, -2.5));
        assert_eq!(padded_range(f64::NAN, 1.0, false), (0.0, 1.0));
    }
}
