//! Participants as processes: spawned by the coupler, driven over iceoryx2 through
//! [`protocol::transport::CouplerLink`], watched through their `Child` handles (a dead peer is
//! noticed within a fraction of a second, a hung one at the step deadline), and cleaned up
//! afterwards (shared memory of the run's prefix removed whatever happened).

use crate::driver::{Endpoint, RunError};
use protocol::geometry::Aabb;
use protocol::naming::RunPrefix;
use protocol::participant::{OutputFrame, SetupReply, StateReport, StepInput};
use protocol::transport::{cleanup_prefix, CouplerLink, LinkError};
use protocol::Role;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// How long a started program has to say Hello before it is taken for a non-participant.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(10);

/// Launches `fluid-proc` and the structure process under one fresh service prefix.
pub struct ProcessLauncher {
    prefix: RunPrefix,
    run_id: u64,
    step_timeout: Duration,
    /// The CPU the coupler's thread and the fluid share, and the thread's CPU set before.
    co_located: Option<(usize, libc::cpu_set_t)>,
}

impl ProcessLauncher {
    pub fn new(step_timeout_seconds: f64) -> ProcessLauncher {
        let prefix = RunPrefix::unique();
        let run_id = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(1)
            | 1;
        ProcessLauncher {
            prefix,
            run_id,
            step_timeout: Duration::from_secs_f64(step_timeout_seconds.clamp(0.1, 86_400.0)),
            co_located: None,
        }
    }

    pub fn prefix(&self) -> &RunPrefix {
        &self.prefix
    }

    fn launch(
        &mut self,
        role: Role,
        program: &str,
        args: &[String],
    ) -> Result<Box<dyn Endpoint>, RunError> {
        let link_err = |e: LinkError| RunError::Setup {
            role,
            solver: None,
            message: e.without_step(),
        };
        let link = CouplerLink::create(&self.prefix, role, self.run_id).map_err(link_err)?;
        let exe = resolve_program(program);
        let mut cmd = Command::new(&exe);
        cmd.args(args)
            .arg("--prefix")
            .arg(self.prefix.as_str())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            // Own process group: a Ctrl-C at the terminal reaches only the coupler, which then
            // stops the participants in order.
            .process_group(0);
        if let (Some((_, before)), false) = (self.co_located, role == Role::Fluid) {
            // A child inherits the spawning thread's CPU set: only the fluid keeps the one CPU.
            // SAFETY: sched_setaffinity is a plain system call, safe between fork and exec.
            unsafe {
                cmd.pre_exec(move || {
                    affinity::set(&before);
                    Ok(())
                });
            }
        }
        let child = cmd.spawn().map_err(|e| RunError::Setup {
            role,
            solver: None,
            message: format!("cannot start the {role} program '{}': {e}", exe.display()),
        })?;
        let mut remote = Remote {
            link,
            child: Some(child),
            role,
            solver: program.to_string(),
            capabilities: Vec::new(),
            step: 0,
            set_up: false,
            timeout: self.step_timeout,
            command: format!("{} {}", exe.display(), args.join(" ")),
        };
        let hello = {
            let (link, child) = (&mut remote.link, &mut remote.child);
            link.wait_hello(HELLO_TIMEOUT, &mut || alive(child))
        };
        match hello {
            Ok(h) => {
                if h.role != role {
                    remote.abort();
                    return Err(RunError::Setup {
                        role,
                        solver: None,
                        message: format!(
                            "'{}' introduced itself as a {} participant where a {role} participant was expected",
                            remote.command.trim(),
                            h.role
                        ),
                    });
                }
                remote.solver = h.solver.clone();
                remote.capabilities = h.capabilities.clone();
                Ok(Box::new(remote))
            }
            Err(e) => {
                remote.abort();
                Err(RunError::Setup {
                    role,
                    solver: None,
                    message: format!(
                        "'{}' is not a working {role} participant: {} (a {role} participant opens the run's {role} services and says Hello within {} s; its own error, if any, is on stderr above)",
                        remote.command.trim(),
                        e.without_step(),
                        HELLO_TIMEOUT.as_secs()
                    ),
                })
            }
        }
    }
}

impl crate::run::Launcher for ProcessLauncher {
    fn fluid(&mut self) -> Result<Box<dyn Endpoint>, RunError> {
        self.launch(Role::Fluid, "fluid-proc", &[])
    }

    fn structure(
        &mut self,
        model: &str,
        command: Option<&str>,
    ) -> Result<Box<dyn Endpoint>, RunError> {
        match command {
            Some(cmd) => {
                let words = split_command(cmd)
                    .map_err(|e| RunError::Other(format!("structure command '{cmd}': {e}")))?;
                let (program, args) = words
                    .split_first()
                    .ok_or_else(|| RunError::Other("the structure command is empty".into()))?;
                self.launch(Role::Structure, program, args)
            }
            None => self.launch(
                Role::Structure,
                "struct-proc",
                &["--model".to_string(), model.to_string()],
            ),
        }
    }

    fn co_locate(&mut self) -> Option<String> {
        let before = affinity::get()?;
        let allowed = affinity::count(&before);
        if allowed < 2 || self.co_located.is_some() {
            return None;
        }
        // Threads started later inherit the set: start rayon's global pool on all CPUs first.
        let _ = rayon::current_num_threads();
        let cpu = affinity::current_cpu().filter(|&c| affinity::has(&before, c))?;
        if !affinity::set(&affinity::only(cpu)) {
            return None;
        }
        self.co_located = Some((cpu, before));
        Some(format!(
            "processes: the coupler and fluid-proc share CPU {cpu} (a serial fluid and the coupler take turns every step: a hand-over is a switch on one CPU, not the wake-up of an idle one); the structure process keeps the other {} CPU(s) (run.co_locate)",
            allowed - 1
        ))
    }

    fn finish(&mut self) {
        if let Some((_, before)) = self.co_located.take() {
            affinity::set(&before);
        }
        if let Err(e) = cleanup_prefix(&self.prefix) {
            eprintln!(
                "coupler: shared memory of run {} not fully removed: {e}",
                self.prefix
            );
        }
    }
}

/// A bare program name is looked up next to the coupler executable first, then on PATH.
pub fn resolve_program(program: &str) -> PathBuf {
    if !program.contains('/') {
        if let Ok(exe) = std::env::current_exe() {
            if let Some(dir) = exe.parent() {
                let candidate = dir.join(program);
                if candidate.is_file() {
                    return candidate;
                }
                // Test binaries live in target/<profile>/deps; the programs one level up.
                if let Some(up) = dir.parent() {
                    let candidate = up.join(program);
                    if dir.ends_with("deps") && candidate.is_file() {
                        return candidate;
                    }
                }
            }
        }
    }
    PathBuf::from(program)
}

/// Splits a command line into words: whitespace separates, single or double quotes group.
pub fn split_command(cmd: &str) -> Result<Vec<String>, String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let mut in_word = false;
    let mut quote: Option<char> = None;
    for c in cmd.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => cur.push(c),
            None if c == '"' || c == '\'' => {
                quote = Some(c);
                in_word = true;
            }
            None if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut cur));
                    in_word = false;
                }
            }
            None => {
                cur.push(c);
                in_word = true;
            }
        }
    }
    if quote.is_some() {
        return Err("unbalanced quote".into());
    }
    if in_word {
        words.push(cur);
    }
    Ok(words)
}

fn alive(child: &mut Option<Child>) -> Result<(), String> {
    let Some(c) = child.as_mut() else {
        return Err("the process was already stopped".into());
    };
    match c.try_wait() {
        Ok(None) => Ok(()),
        Ok(Some(status)) => Err(describe_exit(status)),
        Err(e) => Err(format!("cannot query the process: {e}")),
    }
}

fn describe_exit(status: std::process::ExitStatus) -> String {
    if let Some(sig) = status.signal() {
        let name = match sig {
            libc::SIGKILL => " (SIGKILL)",
            libc::SIGSEGV => " (SIGSEGV)",
            libc::SIGABRT => " (SIGABRT)",
            libc::SIGTERM => " (SIGTERM)",
            libc::SIGINT => " (SIGINT)",
            _ => "",
        };
        format!("the process was killed by signal {sig}{name}")
    } else {
        format!(
            "the process exited with status {}",
            status.code().unwrap_or(-1)
        )
    }
}

/// One participant process.
pub struct Remote {
    link: CouplerLink,
    child: Option<Child>,
    role: Role,
    solver: String,
    capabilities: Vec<String>,
    /// The step whose exchange is under way (for messages).
    step: u64,
    /// The setup was answered (errors before it are "at setup").
    set_up: bool,
    timeout: Duration,
    command: String,
}

impl Remote {
    fn err(&self, e: LinkError) -> RunError {
        let solver = Some(self.solver.clone());
        match e {
            LinkError::Participant { role, error } if !self.set_up => RunError::Setup {
                role,
                solver,
                message: error.without_step(),
            },
            other if !self.set_up => RunError::Setup {
                role: self.role,
                solver,
                message: other.without_step(),
            },
            LinkError::Participant { role, error } => RunError::Participant {
                role,
                solver: self.solver.clone(),
                step: self.step,
                error,
            },
            other => RunError::Link {
                role: self.role,
                solver,
                step: self.step,
                message: other.without_step(),
            },
        }
    }

    /// Waits up to `limit` for the process to exit, then kills it; always reaps it.
    fn reap(&mut self, limit: Duration) {
        if let Some(mut c) = self.child.take() {
            let t0 = Instant::now();
            loop {
                match c.try_wait() {
                    Ok(Some(_)) => return,
                    Ok(None) if t0.elapsed() < limit => {
                        std::thread::sleep(Duration::from_millis(5))
                    }
                    _ => {
                        let _ = c.kill();
                        let _ = c.wait();
                        return;
                    }
                }
            }
        }
    }
}

macro_rules! with_alive {
    ($self:ident, |$link:ident, $alive:ident| $body:expr) => {{
        let (link, child) = (&mut $self.link, &mut $self.child);
        let $link = link;
        let mut f = || alive(child);
        let $alive: &mut dyn FnMut() -> Result<(), String> = &mut f;
        $body
    }};
}

impl Endpoint for Remote {
    fn role(&self) -> Role {
        self.role
    }

    fn solver(&self) -> String {
        self.solver.clone()
    }

    fn capabilities(&self) -> Vec<String> {
        self.capabilities.clone()
    }

    fn setup(&mut self, payload: &[u8], report_box: Option<Aabb>) -> Result<SetupReply, RunError> {
        let timeout = self.timeout.max(Duration::from_secs(60));
        let r = with_alive!(self, |link, a| link.setup(
            payload.to_vec(),
            report_box,
            timeout,
            a
        ));
        let reply = r.map_err(|e| self.err(e))?;
        self.set_up = true;
        Ok(reply)
    }

    fn restore(&mut self, step: u64, payload: &[u8]) -> Result<(), RunError> {
        self.step = step;
        self.set_up = true;
        let timeout = self.timeout.max(Duration::from_secs(60));
        let r = with_alive!(self, |link, a| link.restore(payload.to_vec(), timeout, a));
        r.map_err(|e| self.err(e))
    }

    fn initial_report(&mut self, step: u64, out: &mut StateReport) -> Result<(), RunError> {
        self.step = step;
        let timeout = self.timeout.max(Duration::from_secs(60));
        let r = with_alive!(self, |link, a| link.recv_state(step, timeout, a, out));
        r.map_err(|e| self.err(e))?;
        crate::driver::check_report_step(self.role, &self.solver, step, step, out)
    }

    fn start_step(&mut self, input: &StepInput) -> Result<(), RunError> {
        self.step = input.step;
        self.link.send_step(input).map_err(|e| self.err(e))
    }

    fn finish_step(&mut self, step: u64, out: &mut StateReport) -> Result<(), RunError> {
        let timeout = self.timeout;
        let r = with_alive!(self, |link, a| link.recv_state(step, timeout, a, out));
        r.map_err(|e| self.err(e))?;
        crate::driver::check_report_step(self.role, &self.solver, self.step, step, out)?;
        self.step = step;
        Ok(())
    }

    fn output_frame(&mut self, _step: u64) -> Result<OutputFrame, RunError> {
        let timeout = self.timeout.max(Duration::from_secs(60));
        let r = with_alive!(self, |link, a| link.output_frame(timeout, a));
        r.map_err(|e| self.err(e))
    }

    fn checkpoint(&mut self, _step: u64) -> Result<Option<Vec<u8>>, RunError> {
        let timeout = self.timeout.max(Duration::from_secs(60));
        let r = with_alive!(self, |link, a| link.checkpoint(timeout, a));
        r.map_err(|e| self.err(e))
    }

    fn shutdown(&mut self) -> Result<(), RunError> {
        let r = with_alive!(self, |link, a| link.shutdown(Duration::from_secs(5), a));
        self.reap(Duration::from_secs(2));
        r.map_err(|e| self.err(e))
    }

    fn abort(&mut self) {
        // Ask politely first (a participant that is still listening exits at once), then kill.
        let _ = self.link.send(&protocol::messages::Down::Shutdown);
        self.reap(Duration::from_millis(300));
    }
}

impl Drop for Remote {
    fn drop(&mut self) {
        self.reap(Duration::from_millis(100));
    }
}

/// The CPU set of the calling thread (Linux `sched_*affinity`).
mod affinity {
    use libc::{cpu_set_t, CPU_COUNT, CPU_ISSET, CPU_SET, CPU_SETSIZE, CPU_ZERO};
    use std::mem::{size_of, zeroed};

    pub fn get() -> Option<cpu_set_t> {
        // SAFETY: a zeroed cpu_set_t is valid; the call writes at most its size.
        unsafe {
            let mut set: cpu_set_t = zeroed();
            (libc::sched_getaffinity(0, size_of::<cpu_set_t>(), &mut set) == 0).then_some(set)
        }
    }

    /// Sets the calling thread's CPU set; false if refused.
    pub fn set(set: &cpu_set_t) -> bool {
        // SAFETY: reads the set only.
        unsafe { libc::sched_setaffinity(0, size_of::<cpu_set_t>(), set) == 0 }
    }

    pub fn count(set: &cpu_set_t) -> usize {
        // SAFETY: reads the set only.
        unsafe { CPU_COUNT(set) as usize }
    }

    pub fn has(set: &cpu_set_t, cpu: usize) -> bool {
        // SAFETY: the index is checked against the set's size.
        cpu < CPU_SETSIZE as usize && unsafe { CPU_ISSET(cpu, set) }
    }

    pub fn only(cpu: usize) -> cpu_set_t {
        // SAFETY: as in `get`; `cpu` is below CPU_SETSIZE (checked by `has`).
        unsafe {
            let mut set: cpu_set_t = zeroed();
            CPU_ZERO(&mut set);
            CPU_SET(cpu, &mut set);
            set
        }
    }

    /// The CPU the calling thread runs on now.
    pub fn current_cpu() -> Option<usize> {
        // SAFETY: no arguments.
        let c = unsafe { libc::sched_getcpu() };
        (c >= 0).then_some(c as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::Launcher;

    #[test]
    fn co_locating_pins_the_thread_to_one_cpu_and_finish_gives_its_set_back() {
        let before = affinity::get().expect("the thread's CPU set");
        let n = affinity::count(&before);
        let mut l = ProcessLauncher::new(10.0);
        let line = l.co_locate();
        if n < 2 {
            assert!(line.is_none(), "one CPU: nothing to share");
            return;
        }
        let line = line.expect("two or more CPUs: the fluid shares the coupler's");
        let pinned = affinity::get().unwrap();
        assert_eq!(affinity::count(&pinned), 1);
        let cpu = l.co_located.unwrap().0;
        assert!(affinity::has(&pinned, cpu) && affinity::has(&before, cpu));
        assert!(line.contains(&format!("CPU {cpu}")), "{line}");
        assert!(l.co_locate().is_none(), "a second call changes nothing");
        l.finish();
        let after = affinity::get().unwrap();
        assert_eq!(affinity::count(&after), n);
        assert!((0..libc::CPU_SETSIZE as usize)
            .all(|c| affinity::has(&after, c) == affinity::has(&before, c)));
    }
}
