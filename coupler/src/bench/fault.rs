//! `dead-peer`: how long a three-process run takes to end after a participant dies or stops.
//!
//! The worker starts `coupler run` (the paper scene, far more steps than it reaches, no visual
//! output) as its own child, waits until both participants run and the step loop has begun
//! (`history.csv` exists), lets it run [`RUN_BEFORE_FAULT`] more, then injects the fault and
//! times the coupler's exit. A killed participant (SIGKILL) is found by the liveness check of
//! every wait; a stopped one (SIGSTOP) is alive and silent, so only the step deadline
//! (`--step-timeout`, [`STOP_DEADLINE_S`] here) finds it, and its time beyond the deadline is
//! its latency. The run must end "failed" with a message naming the process, and leave nothing
//! in `/dev/shm`; otherwise the row is "failed" with what was wrong.

use super::config::{Config, Outcome};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Step deadline of the stopped-participant fault [s].
pub const STOP_DEADLINE_S: f64 = 1.0;
/// How long the step loop runs before the fault.
const RUN_BEFORE_FAULT: Duration = Duration::from_millis(200);
/// Watchdog of every wait of the case: start-up, and the exit after the fault.
const WATCHDOG: Duration = Duration::from_secs(60);

/// Children of `pid` with their command names (from `/proc`).
fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in rd.flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        let (Some(open), Some(close)) = (stat.find('('), stat.rfind(')')) else {
            continue;
        };
        let ppid = stat[close + 1..]
            .split_whitespace()
            .nth(1)
            .and_then(|v| v.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push((p, stat[open + 1..close].to_string()));
        }
    }
    out
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) has no memory-safety preconditions; pid is a child of our child.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

/// Files of the run of coupler `pid` still in `/dev/shm` (its prefix is `fsi_<pid:x>_`).
fn shm_left(pid: u32) -> usize {
    let start = format!("fsi_{pid:x}_");
    std::fs::read_dir("/dev/shm")
        .map(|rd| {
            rd.flatten()
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.starts_with(&start) || n.starts_with(&format!("iox2_{start}"))
                })
                .count()
        })
        .unwrap_or(0)
}

/// Runs one fault of `c.fault` (see the module documentation).
pub fn dead_peer(c: &Config) -> Result<Outcome, String> {
    let (victim, sig, role) = match c.fault.as_str() {
        "kill-fluid" => ("fluid-proc", libc::SIGKILL, "fluid process"),
        "kill-structure" => ("struct-proc", libc::SIGKILL, "structure process"),
        "stop-fluid" => ("fluid-proc", libc::SIGSTOP, "fluid process"),
        o => {
            return Err(format!(
                "fault '{o}': allowed kill-fluid, kill-structure, stop-fluid"
            ))
        }
    };
    let exe = std::env::current_exe().map_err(|e| format!("the coupler executable: {e}"))?;
    let out = Path::new(&c.out_dir);
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .args(["--steps", "100000000", "--no-visual", "--out"])
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if sig == libc::SIGSTOP {
        cmd.args(["--step-timeout", &STOP_DEADLINE_S.to_string()]);
    }
    let mut coupler = cmd
        .spawn()
        .map_err(|e| format!("cannot start coupler run: {e}"))?;
    let pid = coupler.id();
    let t_start = Instant::now();
    // Until both participants run and the step loop has begun.
    let mut target = None;
    loop {
        let kids = children_of(pid);
        let both = ["fluid-proc", "struct-proc"]
            .iter()
            .all(|n| kids.iter().any(|k| k.1 == *n));
        if both && out.join("history.csv").exists() {
            target = kids.iter().find(|k| k.1 == victim).map(|k| k.0);
        }
        if target.is_some() {
            break;
        }
        if let Ok(Some(st)) = coupler.try_wait() {
            return Err(format!("coupler run ended before the fault ({st})"));
        }
        if t_start.elapsed() > WATCHDOG {
            let _ = coupler.kill();
            let _ = coupler.wait();
            return Err(format!(
                "the run did not start its step loop in {WATCHDOG:?}"
            ));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let target = target.expect("found above");
    std::thread::sleep(RUN_BEFORE_FAULT);
    let t0 = Instant::now();
    signal(target, sig);
    let status = loop {
        if let Ok(Some(st)) = coupler.try_wait() {
            break Some(st);
        }
        if t0.elapsed() > WATCHDOG {
            break None;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let latency = t0.elapsed().as_secs_f64();
    if sig == libc::SIGSTOP {
        // Killed by the coupler by now; never leave a stopped process behind.
        signal(target, libc::SIGCONT);
    }
    let Some(status) = status else {
        let _ = coupler.kill();
        let _ = coupler.wait();
        return Err(format!(
            "coupler still ran {WATCHDOG:?} after {victim} got signal {sig}"
        ));
    };
    let summary: serde_json::Value = std::fs::read_to_string(out.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default();
    let message = summary["message"].as_str().unwrap_or("").to_string();
    let left = shm_left(pid);
    let mut problems = Vec::new();
    if status.success() {
        problems.push("the coupler exited with success".to_string());
    }
    if summary["status"] != "failed" || !message.contains(role) {
        problems.push(format!(
            "summary.json does not say the {role} failed: status {}, '{message}'",
            summary["status"]
        ));
    }
    if left > 0 {
        problems.push(format!("{left} files of the run left in /dev/shm"));
    }
    let metric = "seconds from the fault to the coupler's exit";
    let mut o = if problems.is_empty() {
        Outcome::ok(f64::NAN, metric, latency)
    } else {
        Outcome::failed("failed", problems.join("; "), metric)
    };
    o.solve_s = latency;
    o.message = if o.message.is_empty() {
        message
    } else {
        o.message
    };
    o = o
        .with("exit_after_fault_s", latency)
        .with("steps", summary["steps"].as_f64().unwrap_or(f64::NAN))
        .with("shm_files_left", left as f64);
    if sig == libc::SIGSTOP {
        o = o
            .with("deadline_s", STOP_DEADLINE_S)
            .with("beyond_deadline_s", latency - STOP_DEADLINE_S);
    }
    Ok(o)
}
