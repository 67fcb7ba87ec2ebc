//! Per-run unique service prefixes and the names of the services below them.
//!
//! Every run (and every test) gets its own prefix, passed to the participants on their command
//! line; iceoryx2 then puts it on every shared-memory segment and file, so concurrent runs never
//! collide and the coupler can remove everything of a run by its prefix afterwards.

use crate::Role;
use std::sync::atomic::{AtomicU64, Ordering};

/// A validated service prefix: ASCII letters, digits and `_`, 1 to 40 characters
/// (it becomes part of file names in `/dev/shm`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPrefix(String);

impl RunPrefix {
    /// A fresh prefix unique on this machine: process id, wall-clock nanoseconds, counter.
    pub fn unique() -> RunPrefix {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        let c = COUNTER.fetch_add(1, Ordering::Relaxed);
        RunPrefix(format!(
            "fsi_{:x}_{:x}_{:x}",
            std::process::id(),
            nanos & 0xffff_ffff_ffff,
            c
        ))
    }

    /// Parse a prefix given on a command line.
    pub fn parse(s: &str) -> Result<RunPrefix, String> {
        if s.is_empty() || s.len() > 40 {
            return Err(format!("service prefix '{s}' must have 1 to 40 characters"));
        }
        if !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(format!(
                "service prefix '{s}' may contain only ASCII letters, digits and '_'"
            ));
        }
        Ok(RunPrefix(s.to_string()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Name of one channel of one role, e.g. `fluid/step_down`.
    pub fn service(&self, role: Role, channel: Channel) -> String {
        format!("{}/{}/{}", self.0, role.as_str(), channel.as_str())
    }
}

impl std::fmt::Display for RunPrefix {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The channels between the coupler and one participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Control messages coupler → participant (bincode bytes).
    ControlDown,
    /// Control messages participant → coupler (bincode bytes).
    ControlUp,
    /// Per-step input coupler → participant (forces, mesh positions).
    StepDown,
    /// Per-step state participant → coupler (positions, velocities).
    StateUp,
    /// Wake-up events coupler → participant.
    EventDown,
    /// Wake-up events participant → coupler.
    EventUp,
}

impl Channel {
    pub fn as_str(self) -> &'static str {
        match self {
            Channel::ControlDown => "ctl_down",
            Channel::ControlUp => "ctl_up",
            Channel::StepDown => "step_down",
            Channel::StateUp => "state_up",
            Channel::EventDown => "ev_down",
            Channel::EventUp => "ev_up",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unique_prefixes_differ_and_parse_back() {
        let a = RunPrefix::unique();
        let b = RunPrefix::unique();
        assert_ne!(a, b);
        assert_eq!(RunPrefix::parse(a.as_str()).unwrap(), a);
        assert!(RunPrefix::parse("bad/prefix").is_err());
        assert!(RunPrefix::parse("").is_err());
    }
}
