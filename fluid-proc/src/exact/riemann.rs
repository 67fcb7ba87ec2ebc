//! Exact solution of the Riemann problem for the 1-D Euler equations of an ideal gas
//! (Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics", ch. 4): the star
//! pressure p* solves f_L(p*) + f_R(p*) + (u_R − u_L) = 0 with the shock/rarefaction
//! functions f_K; the solution is self-similar in ξ = (x − x0)/t.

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

impl Riemann {
    /// Solves for p*, u* (Newton on the pressure function, to 1e-14 relative).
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
}
