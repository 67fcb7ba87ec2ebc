//! Test harness: a watchdog so that nothing hangs CI, a guard that removes a run's shared
//! memory and asserts nothing is left, a guard for a spawned participant process, and a
//! minimal test-side coupler ([`TestRun`]) built on [`CouplerLink`].

use crate::echo::ScriptSetup;
use protocol::geometry::Aabb;
use protocol::naming::RunPrefix;
use protocol::participant::{SetupReply, StateReport, StepInput};
use protocol::transport::{cleanup_prefix, leftovers, CouplerLink, LinkError};
use protocol::Role;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Default limit of one test.
pub const TEST_LIMIT: Duration = Duration::from_secs(60);
/// Generous timeout of an exchange in tests that expect an answer.
pub const ANSWER: Duration = Duration::from_secs(20);

/// Aborts the whole test process if it is still alive after the limit (a hang must fail CI,
/// not block it). Cancelled on drop.
pub struct Watchdog {
    cancel: Option<mpsc::Sender<()>>,
}

impl Watchdog {
    pub fn new(name: &str, limit: Duration) -> Watchdog {
        let (tx, rx) = mpsc::channel::<()>();
        let name = name.to_string();
        std::thread::spawn(move || {
            if let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(limit) {
                eprintln!("watchdog: test '{name}' still running after {limit:?}; aborting");
                std::process::abort();
            }
        });
        Watchdog { cancel: Some(tx) }
    }
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        if let Some(tx) = self.cancel.take() {
            let _ = tx.send(());
        }
    }
}

/// Removes everything of the prefix on drop and asserts that nothing is left (in `/dev/shm`
/// and iceoryx2's directory).
pub struct ShmGuard {
    pub prefix: RunPrefix,
}

impl ShmGuard {
    pub fn new(prefix: RunPrefix) -> ShmGuard {
        ShmGuard { prefix }
    }

    /// Files of the run now in `/dev/shm`.
    pub fn shm_files(&self) -> Vec<PathBuf> {
        leftovers(&self.prefix)
            .into_iter()
            .filter(|p| p.starts_with("/dev/shm"))
            .collect()
    }
}

impl Drop for ShmGuard {
    fn drop(&mut self) {
        let cleaned = cleanup_prefix(&self.prefix);
        let left = leftovers(&self.prefix);
        if !std::thread::panicking() {
            assert!(
                cleaned.is_ok(),
                "cleanup of {} failed: {cleaned:?}",
                self.prefix
            );
            assert!(
                left.is_empty(),
                "run {} left files behind: {left:?}",
                self.prefix
            );
        }
    }
}

/// A spawned participant process; killed and reaped on drop if still running.
pub struct Peer {
    pub child: Child,
    pub pid: u32,
    status: Option<ExitStatus>,
}

impl Peer {
    pub fn spawn(exe: &Path, args: &[String]) -> Peer {
        let child = Command::new(exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", exe.display()));
        let pid = child.id();
        Peer {
            child,
            pid,
            status: None,
        }
    }

    /// `Err` once the process has exited (what the coupler's liveness check does).
    pub fn alive(&mut self) -> Result<(), String> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        match self.status {
            None => Ok(()),
            Some(s) => Err(format!("process {} exited ({s})", self.pid)),
        }
    }

    /// Waits up to `limit` for the exit; the status, or None if still running.
    pub fn wait_exit(&mut self, limit: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < limit {
            if self.alive().is_err() {
                return self.status;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }

    /// Its stderr (after it exited).
    pub fn stderr(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }

    pub fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill on a pid we spawned and have not reaped yet.
        unsafe {
            libc::kill(self.pid as libc::pid_t, sig);
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if self.alive().is_ok() {
            self.signal(libc::SIGKILL);
            let _ = self.child.wait();
        }
    }
}

/// A test-side coupler driving one scripted participant through [`CouplerLink`]. Fields drop
/// in order: link, participant process, shared-memory guard (asserts), watchdog.
pub struct TestRun {
    pub link: CouplerLink,
    pub peer: Peer,
    pub shm: ShmGuard,
    _dog: Watchdog,
}

impl TestRun {
    /// Creates the services of `role` under a fresh prefix and starts `exe --prefix P args…`.
    pub fn start(name: &str, exe: &Path, role: Role, args: &[&str]) -> TestRun {
        let dog = Watchdog::new(name, TEST_LIMIT);
        let prefix = RunPrefix::unique();
        let shm = ShmGuard::new(prefix.clone());
        let link = CouplerLink::create(&prefix, role, 7).expect("coupler services");
        let mut argv = vec!["--prefix".to_string(), prefix.to_string()];
        argv.extend(args.iter().map(|s| s.to_string()));
        let peer = Peer::spawn(exe, &argv);
        TestRun {
            link,
            peer,
            shm,
            _dog: dog,
        }
    }

    pub fn prefix(&self) -> &RunPrefix {
        &self.shm.prefix
    }

    pub fn hello(&mut self) -> Result<protocol::messages::Hello, LinkError> {
        let TestRun { link, peer, .. } = self;
        link.wait_hello(ANSWER, &mut || peer.alive())
    }

    pub fn setup(
        &mut self,
        setup: &ScriptSetup,
        report_box: Option<Aabb>,
    ) -> Result<SetupReply, LinkError> {
        let payload = protocol::codec::encode(setup).unwrap();
        let TestRun { link, peer, .. } = self;
        link.setup(payload, report_box, ANSWER, &mut || peer.alive())
    }

    pub fn state(&mut self, step: u64, timeout: Duration) -> Result<StateReport, LinkError> {
        let mut out = StateReport::default();
        let TestRun { link, peer, .. } = self;
        link.recv_state(step, timeout, &mut || peer.alive(), &mut out)?;
        Ok(out)
    }

    /// Sends the input of `input.step` and returns the state of the next step.
    pub fn step(&mut self, input: &StepInput, timeout: Duration) -> Result<StateReport, LinkError> {
        self.link.send_step(input)?;
        self.state(input.step + 1, timeout)
    }

    pub fn shutdown(&mut self) -> Result<(), LinkError> {
        let TestRun { link, peer, .. } = self;
        link.shutdown(ANSWER, &mut || peer.alive())
    }
}
