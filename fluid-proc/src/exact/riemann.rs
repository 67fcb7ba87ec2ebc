//! Exact solution of the Riemann problem for the 1-D Euler equations of an ideal gas
//! (Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics", ch. 4): the star
//! pressure p* solves f_L(p*) + f_R(p*) + (u_R − u_L) = 0 with the shock/rarefaction
//! functions f_K; the solution is self-similar in ξ = (x − x0)/t. Two states generate a vacuum
//! (no star region) when u_R − u_L ≥ 2(c_L + c_R)/(γ − 1) (Toro §4.3.4, the pressure positivity
//! condition): [`Riemann::checked`] refuses them, and any other pair of states has a solution,
//! however close to a vacuum (Toro's test 2, the "123 problem").

/// Primitive state (ρ, u, p).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Primitive {
    pub rho: f64,
    pub u: f64,
    pub p: f64,
}

/// The solved Riemann problem.
#[derive(Debug, Clone, Copy)]
pub struct Riemann {
    pub left: Primitive,
    pub right: Primitive,
    pub gamma: f64,
    /// Star-region pressure and velocity.
    pub p_star: f64,
    pub u_star: f64,
}

/// Sound speed √(γ p/ρ) of a state.
pub fn sound_speed(s: &Primitive, gamma: f64) -> f64 {
    (gamma * s.p / s.rho).sqrt()
}

impl Riemann {
    /// Checks the states (ρ, p > 0 and finite, u finite, γ > 1) and that they do not generate a
    /// vacuum, then solves; the error says which condition fails and by how much.
    pub fn checked(left: Primitive, right: Primitive, gamma: f64) -> Result<Riemann, String> {
        if !(gamma > 1.0 && gamma.is_finite()) {
            return Err(format!("gamma = {gamma} must be > 1"));
        }
        for (side, s) in [("left", &left), ("right", &right)] {
            if !(s.rho > 0.0 && s.rho.is_finite()) {
                return Err(format!("{side} density {} must be > 0", s.rho));
            }
            if !(s.p > 0.0 && s.p.is_finite()) {
                return Err(format!("{side} pressure {} must be > 0", s.p));
            }
            if !s.u.is_finite() {
                return Err(format!("{side} velocity {} must be finite", s.u));
            }
        }
        let critical =
            2.0 * (sound_speed(&left, gamma) + sound_speed(&right, gamma)) / (gamma - 1.0);
        let du = right.u - left.u;
        if du >= critical {
            return Err(format!(
                "these states generate a vacuum: u_R − u_L = {du} ≥ 2(c_L + c_R)/(γ − 1) = {critical:.6} \
                 (the pressure positivity condition, Toro §4.3.4), so no gas fills the middle of the \
                 tube; a particle method needs gas everywhere (lower the separation speed below {critical:.6})"
            ));
        }
        Ok(Riemann::new(left, right, gamma))
    }

    /// Solves for p*, u* (Newton on the pressure function, to 1e-14 relative). The states must
    /// not generate a vacuum ([`Riemann::checked`] says whether they do).
    pub fn new(left: Primitive, right: Primitive, gamma: f64) -> Riemann {
        let g = gamma;
        let cl = (g * left.p / left.rho).sqrt();
        let cr = (g * right.p / right.rho).sqrt();
        let f = |p: f64, s: &Primitive, c: f64| -> (f64, f64) {
            if p > s.p {
                let a = 2.0 / ((g + 1.0) * s.rho);
                let b = (g - 1.0) / (g + 1.0) * s.p;
                let q = (a / (p + b)).sqrt();
                ((p - s.p) * q, q * (1.0 - 0.5 * (p - s.p) / (b + p)))
            } else {
                let pr = p / s.p;
                (
                    2.0 * c / (g - 1.0) * (pr.powf((g - 1.0) / (2.0 * g)) - 1.0),
                    1.0 / (s.rho * c) * pr.powf(-(g + 1.0) / (2.0 * g)),
                )
            }
        };
        // Two-rarefaction guess.
        let z = (g - 1.0) / (2.0 * g);
        let mut p = ((cl + cr - 0.5 * (g - 1.0) * (right.u - left.u))
            / (cl / left.p.powf(z) + cr / right.p.powf(z)))
        .powf(1.0 / z)
        .max(1e-12);
        for _ in 0..100 {
            let (fl, dl) = f(p, &left, cl);
            let (fr, dr) = f(p, &right, cr);
            let pn = (p - (fl + fr + right.u - left.u) / (dl + dr)).max(1e-14 * p);
            let done = (pn - p).abs() < 1e-14 * (pn + p);
            p = pn;
            if done {
                break;
            }
        }
        let (fl, _) = f(p, &left, cl);
        let (fr, _) = f(p, &right, cr);
        Riemann {
            left,
            right,
            gamma,
            p_star: p,
            u_star: 0.5 * (left.u + right.u) + 0.5 * (fr - fl),
        }
    }

    /// Speeds of the outermost wave fronts (ξ of the left wave's head, of the right wave's
    /// head): a shock's speed, or a rarefaction's head speed u ∓ c.
    pub fn extent(&self) -> (f64, f64) {
        let g = self.gamma;
        let front = |s: &Primitive, sign: f64| -> f64 {
            let c = sound_speed(s, g);
            if self.p_star > s.p {
                s.u + sign
                    * c
                    * ((g + 1.0) / (2.0 * g) * self.p_star / s.p + (g - 1.0) / (2.0 * g)).sqrt()
            } else {
                s.u + sign * c
            }
        };
        (front(&self.left, -1.0), front(&self.right, 1.0))
    }

    /// The speed at which a fixed wall disturbs the gas of state `s` next to it: the front of
    /// the wave it sends into the gas (a reflected shock if the gas moves toward the wall, a
    /// rarefaction's head if it moves away, none at rest). `wall_on_left`: the wall is at the
    /// gas's left end. The speed is signed along x (≥ 0 for a left wall, ≤ 0 for a right one).
    pub fn wall_front(s: Primitive, gamma: f64, wall_on_left: bool) -> f64 {
        let sign = if wall_on_left { 1.0 } else { -1.0 };
        // Velocity of the gas away from the wall.
        let away = sign * s.u;
        if away == 0.0 {
            0.0
        } else if away > 0.0 {
            s.u + sign * sound_speed(&s, gamma)
        } else {
            // The wall is a mirror: the gas meets its own image moving the other way.
            let image = Primitive { u: -s.u, ..s };
            let r = if wall_on_left {
                Riemann::new(image, s, gamma)
            } else {
                Riemann::new(s, image, gamma)
            };
            let (lo, hi) = r.extent();
            if wall_on_left {
                hi
            } else {
                lo
            }
        }
    }

    /// The state at ξ = (x − x0)/t.
    pub fn sample(&self, xi: f64) -> Primitive {
        let g = self.gamma;
        let (ps, us) = (self.p_star, self.u_star);
        let gm = (g - 1.0) / (g + 1.0);
        if xi <= us {
            let s = self.left;
            let c = (g * s.p / s.rho).sqrt();
            if ps > s.p {
                let sh =
                    s.u - c * ((g + 1.0) / (2.0 * g) * ps / s.p + (g - 1.0) / (2.0 * g)).sqrt();
                if xi < sh {
                    s
                } else {
                    Primitive {
                        rho: s.rho * (ps / s.p + gm) / (gm * ps / s.p + 1.0),
                        u: us,
                        p: ps,
                    }
                }
            } else {
                let cs = c * (ps / s.p).powf((g - 1.0) / (2.0 * g));
                if xi < s.u - c {
                    s
                } else if xi > us - cs {
                    Primitive {
                        rho: s.rho * (ps / s.p).powf(1.0 / g),
                        u: us,
                        p: ps,
                    }
                } else {
                    let t = 2.0 / (g + 1.0) + gm / c * (s.u - xi);
                    Primitive {
                        rho: s.rho * t.powf(2.0 / (g - 1.0)),
                        u: 2.0 / (g + 1.0) * (c + 0.5 * (g - 1.0) * s.u + xi),
                        p: s.p * t.powf(2.0 * g / (g - 1.0)),
                    }
                }
            }
        } else {
            let s = self.right;
            let c = (g * s.p / s.rho).sqrt();
            if ps > s.p {
                let sh =
                    s.u + c * ((g + 1.0) / (2.0 * g) * ps / s.p + (g - 1.0) / (2.0 * g)).sqrt();
                if xi > sh {
                    s
                } else {
                    Primitive {
                        rho: s.rho * (ps / s.p + gm) / (gm * ps / s.p + 1.0),
                        u: us,
                        p: ps,
                    }
                }
            } else {
                let cs = c * (ps / s.p).powf((g - 1.0) / (2.0 * g));
                if xi > s.u + c {
                    s
                } else if xi < us + cs {
                    Primitive {
                        rho: s.rho * (ps / s.p).powf(1.0 / g),
                        u: us,
                        p: ps,
                    }
                } else {
                    let t = 2.0 / (g + 1.0) - gm / c * (s.u - xi);
                    Primitive {
                        rho: s.rho * t.powf(2.0 / (g - 1.0)),
                        u: 2.0 / (g + 1.0) * (-c + 0.5 * (g - 1.0) * s.u + xi),
                        p: s.p * t.powf(2.0 * g / (g - 1.0)),
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sod_star_state_matches_toro_table() {
        // Toro Table 4.2, test 1: p* = 0.30313, u* = 0.92745.
        let r = Riemann::new(
            Primitive {
                rho: 1.0,
                u: 0.0,
                p: 1.0,
            },
            Primitive {
                rho: 0.125,
                u: 0.0,
                p: 0.1,
            },
            1.4,
        );
        assert!((r.p_star - 0.30313).abs() < 1e-5, "{}", r.p_star);
        assert!((r.u_star - 0.92745).abs() < 1e-5, "{}", r.u_star);
        // Toro: ρ*L = 0.42632, ρ*R = 0.26557.
        assert!((r.sample(0.5).rho - 0.42632).abs() < 1e-5);
        assert!((r.sample(1.2).rho - 0.26557).abs() < 1e-5);
        assert_eq!(r.sample(-2.0).rho, 1.0);
        assert_eq!(r.sample(2.0).rho, 0.125);
    }

    fn state(rho: f64, u: f64, p: f64) -> Primitive {
        Primitive { rho, u, p }
    }

    /// Toro's five tests (table 4.1) against his exact star states (table 4.3), to the digits he
    /// prints: |value − printed| within one unit of the last printed digit, or 10⁻⁵ of the value
    /// where that is larger. His solver stops its Newton iteration at a relative change of
    /// 10⁻⁶ (TOLPRE), which shows in test 5's last digits (p* 1691.647 here against his
    /// 1691.64, u* 8.689774 against 8.68975); the others agree to half a unit.
    #[test]
    fn star_states_of_toros_five_tests_to_his_printed_digits() {
        // (left, right, p* printed, its last digit, u* printed, its last digit)
        let tests = [
            (
                state(1.0, 0.0, 1.0),
                state(0.125, 0.0, 0.1),
                0.30313,
                1e-5,
                0.92745,
                1e-5,
            ),
            (
                state(1.0, -2.0, 0.4),
                state(1.0, 2.0, 0.4),
                0.00189,
                1e-5,
                0.0,
                1e-5,
            ),
            (
                state(1.0, 0.0, 1000.0),
                state(1.0, 0.0, 0.01),
                460.894,
                1e-3,
                19.5975,
                1e-4,
            ),
            (
                state(1.0, 0.0, 0.01),
                state(1.0, 0.0, 100.0),
                46.0950,
                1e-4,
                -6.19633,
                1e-5,
            ),
            (
                state(5.99924, 19.5975, 460.894),
                state(5.99242, -6.19633, 46.0950),
                1691.64,
                1e-2,
                8.68975,
                1e-5,
            ),
        ];
        for (k, (l, r, p, dp, u, du)) in tests.into_iter().enumerate() {
            let s = Riemann::checked(l, r, 1.4).expect("no vacuum");
            let within = |v: f64, printed: f64, unit: f64| {
                (v - printed).abs() <= unit.max(1e-5 * printed.abs())
            };
            assert!(within(s.p_star, p, dp), "test {}: p* = {}", k + 1, s.p_star);
            assert!(within(s.u_star, u, du), "test {}: u* = {}", k + 1, s.u_star);
            if k < 4 {
                // Tests 1–4 to half a unit of his last digit.
                assert!((s.p_star - p).abs() <= 0.5 * dp && (s.u_star - u).abs() <= 0.5 * du);
            }
        }
    }

    #[test]
    fn vacuum_generating_states_are_refused_with_the_reason() {
        // c = √(1.4·0.4) = 0.7483: the critical separation is 2(2c)/0.4 = 7.483.
        let e = Riemann::checked(state(1.0, -4.0, 0.4), state(1.0, 4.0, 0.4), 1.4).unwrap_err();
        assert!(e.contains("vacuum") && e.contains("7.48"), "{e}");
        assert!(Riemann::checked(state(1.0, -3.7, 0.4), state(1.0, 3.7, 0.4), 1.4).is_ok());
        let e = Riemann::checked(state(-1.0, 0.0, 1.0), state(1.0, 0.0, 1.0), 1.4).unwrap_err();
        assert!(e.contains("left density"), "{e}");
        let e = Riemann::checked(state(1.0, 0.0, 1.0), state(1.0, 0.0, 0.0), 1.4).unwrap_err();
        assert!(e.contains("right pressure"), "{e}");
        assert!(Riemann::checked(state(1.0, 0.0, 1.0), state(1.0, 0.0, 1.0), 1.0).is_err());
    }

    #[test]
    fn wave_fronts_and_wall_fronts() {
        let sod = Riemann::new(state(1.0, 0.0, 1.0), state(0.125, 0.0, 0.1), 1.4);
        let (lo, hi) = sod.extent();
        // Head of the rarefaction −c_L = −1.18322, shock speed 1.75216 (Toro's Sod).
        assert!((lo + 1.4f64.sqrt()).abs() < 1e-12, "{lo}");
        assert!((hi - 1.75216).abs() < 1e-5, "{hi}");
        // At rest a wall sends nothing; moving away, a rarefaction head at u ± c.
        assert_eq!(Riemann::wall_front(state(1.0, 0.0, 1.0), 1.4, true), 0.0);
        let away = Riemann::wall_front(state(1.0, 1.0, 1.0), 1.4, true);
        assert!((away - (1.0 + 1.4f64.sqrt())).abs() < 1e-12);
        // Toward it, a reflected shock: in the wall's frame the gas behind it is at rest.
        let s = state(1.0, -2.0, 0.4);
        let w = Riemann::wall_front(s, 1.4, true);
        let image = Riemann::new(state(1.0, 2.0, 0.4), s, 1.4);
        assert!(image.u_star.abs() < 1e-12 && w > 0.0);
        // Rankine–Hugoniot mass flux across the reflected shock: ρ1 (u1 − S) = ρ2 (0 − S).
        let rho2 = image.sample(0.5 * w).rho;
        assert!((s.rho * (s.u - w) + rho2 * w).abs() < 1e-9, "{w} {rho2}");
        let right = Riemann::wall_front(state(1.0, 2.0, 0.4), 1.4, false);
        assert!((right + w).abs() < 1e-12);
    }
}
