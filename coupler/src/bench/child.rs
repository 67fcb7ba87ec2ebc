//! One measured configuration = one child process (`coupler bench-worker <json>`).
//!
//! Why a child: CPU time and peak memory of a run are only clean per process. The parent reaps
//! the child with `wait4`, whose `rusage` covers the child and every descendant it waited for
//! (the fluid and structure processes of a three-process run are reaped by the worker), so
//! `cpu_s` = user + system time of all of them; `peak_rss_mb` is the kernel's `ru_maxrss`, the
//! peak resident set of the largest single process of that tree (not their sum).
//!
//! A wall-clock budget bounds every child: past it the child gets SIGTERM (a coupled run stops
//! cleanly at the end of its step and removes its shared memory), and SIGKILL to its whole
//! process group two seconds later. A run is never allowed to hang the sweep.

use serde::{de::DeserializeOwned, Serialize};
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The line prefix the worker prints its JSON result after.
pub const RESULT_PREFIX: &str = "BENCH-RESULT ";

/// What the parent measured around one child.
#[derive(Debug, Clone)]
pub struct ChildRun<T> {
    /// The worker's result, or why there is none.
    pub result: Result<T, String>,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub peak_rss_mb: f64,
    /// The budget ran out and the child was stopped.
    pub timed_out: bool,
}

/// Runs `exe <subcommand> <json of cfg>` in its own process group under `budget` and parses the
/// `BENCH-RESULT` line of its stdout.
pub fn run_child<C: Serialize, T: DeserializeOwned>(
    exe: &std::path::Path,
    subcommand: &str,
    cfg: &C,
    budget: Duration,
) -> ChildRun<T> {
    let fail = |m: String| ChildRun {
        result: Err(m),
        wall_s: 0.0,
        cpu_s: 0.0,
        peak_rss_mb: 0.0,
        timed_out: false,
    };
    let json = match serde_json::to_string(cfg) {
        Ok(j) => j,
        Err(e) => return fail(format!("cannot encode the configuration: {e}")),
    };
    let t0 = Instant::now();
    let mut child = match Command::new(exe)
        .arg(subcommand)
        .arg(&json)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
    {
        Ok(c) => c,
        Err(e) => return fail(format!("cannot start {}: {e}", exe.display())),
    };
    let pid = child.id() as libc::pid_t;
    // Drain both pipes on threads so that a chatty child never blocks on a full pipe.
    let mut out = child.stdout.take().expect("piped");
    let mut err = child.stderr.take().expect("piped");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain old data; zeroed is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let mut timed_out = false;
    let mut term_sent: Option<Instant> = None;
    loop {
        // SAFETY: pid is our own child; status and usage are valid out-pointers.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return fail(format!("wait4 failed: {e}"));
        }
        let elapsed = t0.elapsed();
        // Ctrl-C or SIGTERM to the parent (the worker has its own process group and does not
        // see a terminal's signal): ask the worker to stop at the end of its step, as a budget
        // overrun does.
        if term_sent.is_none() && crate::run::interrupted() {
            // SAFETY: signalling our own child.
            unsafe { libc::kill(pid, libc::SIGTERM) };
            term_sent = Some(Instant::now());
        }
        match term_sent {
            None if elapsed > budget => {
                timed_out = true;
                // SAFETY: signalling our own child.
                unsafe { libc::kill(pid, libc::SIGTERM) };
                term_sent = Some(Instant::now());
            }
            Some(t) if t.elapsed() > Duration::from_secs(2) => {
                // SAFETY: the child leads its own process group (process_group(0)).
                unsafe { libc::kill(-pid, libc::SIGKILL) };
                term_sent = Some(Instant::now() + Duration::from_secs(3600));
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_millis(if elapsed < Duration::from_secs(1) {
            2
        } else {
            20
        }));
    }
    let wall_s = t0.elapsed().as_secs_f64();
    // Whatever of the group is left (a participant orphaned by a killed worker) goes too.
    // SAFETY: the group is ours; ESRCH (nobody left) is fine.
    unsafe { libc::kill(-pid, libc::SIGKILL) };
    let stdout = t_out.join().unwrap_or_default();
    let stderr = t_err.join().unwrap_or_default();
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let cpu_s = tv(usage.ru_utime) + tv(usage.ru_stime);
    let peak_rss_mb = usage.ru_maxrss as f64 / 1024.0;
    let result = match stdout
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix(RESULT_PREFIX))
    {
        Some(j) => {
            serde_json::from_str::<T>(j).map_err(|e| format!("unreadable worker result: {e}"))
        }
        None => {
            let why = if timed_out {
                format!(
                    "no result within the wall-clock budget of {:.0} s (stopped)",
                    budget.as_secs_f64()
                )
            } else if libc::WIFSIGNALED(status) {
                format!("the worker was killed by signal {}", libc::WTERMSIG(status))
            } else {
                format!(
                    "the worker exited with status {} and no result",
                    libc::WEXITSTATUS(status)
                )
            };
            let tail: String = stderr.lines().rev().take(3).collect::<Vec<_>>().join(" | ");
            Err(if tail.is_empty() {
                why
            } else {
                format!("{why}: {tail}")
            })
        }
    };
    ChildRun {
        result,
        wall_s,
        cpu_s,
        peak_rss_mb,
        timed_out,
    }
}

/// Prints the worker's result line (the worker side of [`run_child`]).
pub fn print_result<T: Serialize>(value: &T) {
    match serde_json::to_string(value) {
        Ok(j) => println!("{RESULT_PREFIX}{j}"),
        Err(e) => eprintln!("coupler: cannot encode the result: {e}"),
    }
}
