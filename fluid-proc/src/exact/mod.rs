//! Exact solutions used by the verification cases.

pub mod riemann;
