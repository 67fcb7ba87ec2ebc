//! Pareto front of (wall time, error) measurements.

/// Indices of the non-dominated points, sorted by time (ties by error, then index).
///
/// Point j dominates i when `time_j ≤ time_i` and `error_j ≤ error_i` with one of them
/// strictly smaller; identical points do not dominate each other, so all copies stay.
/// Points with a non-finite coordinate are ignored.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0.is_finite() && points[i].1.is_finite())
        .collect();
    order.sort_by(|&a, &b| {
        let (pa, pb) = (points[a], points[b]);
        pa.0.total_cmp(&pb.0)
            .then(pa.1.total_cmp(&pb.1))
            .then(a.cmp(&b))
    });
    let mut front = Vec::new();
    let mut best: Option<(f64, f64)> = None;
    for i in order {
        let p = points[i];
        let keep = match best {
            None => true,
            Some(b) => p.1 < b.1 || (p.1 == b.1 && p.0 == b.0),
        };
        if keep {
            front.push(i);
            best = Some(p);
        }
    }
    front
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force definition, to check the sweep against.
    fn dominated(points: &[(f64, f64)], i: usize) -> bool {
        let p = points[i];
        points
            .iter()
            .any(|q| q.0 <= p.0 && q.1 <= p.1 && (q.0 < p.0 || q.1 < p.1))
    }

    #[test]
    fn front_matches_the_definition() {
        let pts = [
            (1.0, 0.5),
            (2.0, 0.1),
            (0.5, 0.9),
            (3.0, 0.2), // dominated by (2, 0.1)
            (2.0, 0.3), // same time, larger error
            (4.0, 0.01),
            (f64::NAN, 0.0),
            (0.5, 0.9), // duplicate stays
            (5.0, f64::INFINITY),
        ];
        let f = pareto_front(&pts);
        assert_eq!(f, vec![2, 7, 0, 1, 5]);
        for i in 0..pts.len() {
            if !(pts[i].0.is_finite() && pts[i].1.is_finite()) {
                continue;
            }
            assert_eq!(f.contains(&i), !dominated(&pts, i), "point {i}");
        }
        assert!(pareto_front(&[]).is_empty());
        assert_eq!(pareto_front(&[(1.0, 1.0)]), vec![0]);
    }

    #[test]
    fn pseudo_random_sets_match_brute_force() {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 20) as f64
        };
        for _ in 0..50 {
            let pts: Vec<(f64, f64)> = (0..30).map(|_| (rnd(), rnd())).collect();
            let f = pareto_front(&pts);
            for i in 0..pts.len() {
                assert_eq!(f.contains(&i), !dominated(&pts, i));
            }
            assert!(f.windows(2).all(|w| pts[w[0]].0 <= pts[w[1]].0));
        }
    }
}
