//! Repeated timings of one configuration and what a difference between two of them resolves.
//!
//! A time comparison (a stage skipped, processes against in-process) runs every configuration
//! of its case several times, interleaved with its baseline (baseline, variant 1, variant 2, …,
//! baseline, …), so that a drift of the machine's load reaches all of them alike. A difference
//! counts as resolved only when the two sets of samples do not overlap: for two sets of five
//! samples of one distribution that happens by chance with probability 2/C(10, 5) = 2/252 <
//! 1 % (three: 2/20 = 10 %, too often to print as a result, so a comparison needs at least
//! [`MIN_RESOLVING`] repeats a side). Otherwise the table says "not resolved".

/// Fewest samples on each side for a difference to count as resolved.
pub const MIN_RESOLVING: usize = 5;

/// Smallest, median and largest of the finite samples of a measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    pub n: usize,
    pub min: f64,
    pub median: f64,
    pub max: f64,
}

impl Spread {
    /// The spread of the finite values of `samples` (n = 0 and NaN figures if none is).
    pub fn of(samples: &[f64]) -> Spread {
        let mut v: Vec<f64> = samples.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return Spread {
                n,
                min: f64::NAN,
                median: f64::NAN,
                max: f64::NAN,
            };
        }
        let median = if !n.is_multiple_of(2) {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Spread {
            n,
            min: v[0],
            median,
            max: v[n - 1],
        }
    }

    /// "median [min–max] ×n" with `digits` decimals.
    pub fn show(&self, digits: usize) -> String {
        if self.n == 0 {
            return "-".into();
        }
        format!(
            "{:.*} [{:.*}–{:.*}] ×{}",
            digits, self.median, digits, self.min, digits, self.max, self.n
        )
    }
}

/// How a variant's time compares with its baseline's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Difference {
    /// Every sample of the variant below every sample of the baseline: the relative saving of
    /// the medians, (base − variant)/base > 0.
    Saving(f64),
    /// Every sample above: the relative cost of the medians, (variant − base)/base > 0.
    Cost(f64),
    /// The samples overlap, or too few were taken: the difference is inside the spread.
    NotResolved,
}

/// The verdict on `variant` against `base` (see the module documentation).
pub fn compare(base: &Spread, variant: &Spread) -> Difference {
    if base.n < MIN_RESOLVING
        || variant.n < MIN_RESOLVING
        || base.median.is_nan()
        || base.median <= 0.0
    {
        return Difference::NotResolved;
    }
    if variant.max < base.min {
        Difference::Saving((base.median - variant.median) / base.median)
    } else if variant.min > base.max {
        Difference::Cost((variant.median - base.median) / base.median)
    } else {
        Difference::NotResolved
    }
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Difference::Saving(s) => write!(f, "saves {:.1}%", 100.0 * s),
            Difference::Cost(c) => write!(f, "costs {:.1}%", 100.0 * c),
            Difference::NotResolved => write!(f, "not resolved"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_samples() {
        let s = Spread::of(&[3.0, 1.0, f64::NAN, 2.0, 10.0]);
        assert_eq!((s.n, s.min, s.median, s.max), (4, 1.0, 2.5, 10.0));
        let s = Spread::of(&[2.0, 1.0, 3.0]);
        assert_eq!((s.n, s.min, s.median, s.max), (3, 1.0, 2.0, 3.0));
        assert_eq!(Spread::of(&[]).n, 0);
    }

    #[test]
    fn a_difference_inside_the_spread_is_not_resolved() {
        let base = Spread::of(&[1.00, 1.05, 0.98, 1.10, 1.02]);
        // Median 30 % lower, but one sample inside the baseline's range.
        let overlapping = Spread::of(&[0.70, 0.69, 0.71, 0.99, 0.70]);
        assert_eq!(compare(&base, &overlapping), Difference::NotResolved);
        let faster = Spread::of(&[0.70, 0.69, 0.71, 0.72, 0.70]);
        match compare(&base, &faster) {
            Difference::Saving(s) => assert!((s - (1.02 - 0.70) / 1.02).abs() < 1e-12, "{s}"),
            d => panic!("{d:?}"),
        }
        let slower = Spread::of(&[1.3, 1.2, 1.25, 1.4, 1.3]);
        assert!(matches!(compare(&base, &slower), Difference::Cost(_)));
        // Disjoint, but three samples a side resolve nothing (10 % by chance).
        let (b3, f3) = (Spread::of(&[1.0, 1.1, 1.05]), Spread::of(&[0.5, 0.6, 0.55]));
        assert_eq!(compare(&b3, &f3), Difference::NotResolved);
        assert_eq!(Difference::NotResolved.to_string(), "not resolved");
    }
}
