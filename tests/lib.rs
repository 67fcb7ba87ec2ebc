//! Shared helpers of the integration tests of the exchange protocol: the echo model the
//! scripted participant simulates (so every received bit can be predicted) and the harness
//! (watchdog, shared-memory guard, process guard, a minimal test-side coupler).

#[path = "src/binaries.rs"]
pub mod binaries;
#[path = "src/echo.rs"]
pub mod echo;
#[path = "src/harness.rs"]
pub mod harness;
/// Helpers of the tests that drive the real binaries (faults, resume, validation).
#[path = "src/real.rs"]
pub mod real;
