//! The coupler's process is killed (-9) mid-run: its participant must notice and exit on its
//! own within seconds, and the run's shared memory must be removable afterwards. In its own
//! test binary because it makes the test process a child subreaper (so the orphaned
//! participant becomes our child and its exit status can be read).

use fsi_tests::harness::{ShmGuard, Watchdog};
use protocol::naming::RunPrefix;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const COUPLER: &str = env!("CARGO_BIN_EXE_scripted_coupler");
const PARTICIPANT: &str = env!("CARGO_BIN_EXE_scripted_participant");

/// Waits for the exit of a (re-parented) child; its wait status, or None after `limit`.
fn wait_pid(pid: i32, limit: Duration) -> Option<i32> {
    let start = Instant::now();
    while start.elapsed() < limit {
        let mut status = 0;
        // SAFETY: waitpid on a pid that is our child (subreaper), non-blocking.
        let r = unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) };
        if r == pid {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[test]
fn a_participant_exits_soon_after_its_coupler_is_killed() {
    let _dog = Watchdog::new("coupler-death", Duration::from_secs(60));
    // SAFETY: prctl with PR_SET_CHILD_SUBREAPER only changes who adopts our orphans.
    let r = unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) };
    assert_eq!(r, 0, "cannot become a child subreaper");

    let mut coupler = Command::new(COUPLER)
        .args(["--participant", PARTICIPANT, "--steps", "4"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start scripted_coupler");
    let mut line = String::new();
    BufReader::new(coupler.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let parts: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(
        parts.first(),
        Some(&"ready"),
        "scripted_coupler said '{line}'"
    );
    let participant: i32 = parts[1].parse().unwrap();
    let _shm = ShmGuard::new(RunPrefix::parse(parts[2]).unwrap());

    // SAFETY: kill of our own child.
    unsafe { libc::kill(coupler.id() as i32, libc::SIGKILL) };
    coupler.wait().unwrap();
    let t0 = Instant::now();
    let status = wait_pid(participant, Duration::from_secs(20))
        .expect("the participant did not exit after its coupler died");
    eprintln!("participant exited {:?} after its coupler", t0.elapsed());
    assert!(
        libc::WIFEXITED(status),
        "participant ended by a signal: {status}"
    );
    assert_ne!(libc::WEXITSTATUS(status), 0, "participant claimed success");
}

/// The participant's parent is not the coupler (e.g. a wrapper script in `--structure CMD`):
/// the death shows only as the coupler's iceoryx2 node turning dead.
#[test]
fn a_participant_not_started_by_the_coupler_notices_its_death_too() {
    let _dog = Watchdog::new("coupler-death-external", Duration::from_secs(60));
    let mut coupler = Command::new(COUPLER)
        .args(["--external", "--steps", "2"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start scripted_coupler");
    let mut out = BufReader::new(coupler.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let prefix = line
        .strip_prefix("prefix ")
        .unwrap_or_else(|| panic!("scripted_coupler said '{line}'"))
        .trim()
        .to_string();
    let _shm = ShmGuard::new(RunPrefix::parse(&prefix).unwrap());
    let mut participant = fsi_tests::harness::Peer::spawn(
        PARTICIPANT.as_ref(),
        &["--prefix".to_string(), prefix.clone()],
    );
    line.clear();
    out.read_line(&mut line).unwrap();
    assert!(line.starts_with("ready"), "scripted_coupler said '{line}'");

    // SAFETY: kill of our own child.
    unsafe { libc::kill(coupler.id() as i32, libc::SIGKILL) };
    coupler.wait().unwrap();
    let t0 = Instant::now();
    let status = participant
        .wait_exit(Duration::from_secs(20))
        .expect("the participant did not exit after its coupler died");
    eprintln!("participant exited {:?} after its coupler", t0.elapsed());
    assert!(!status.success());
    let stderr = participant.stderr();
    assert!(stderr.contains("coupler's node is dead"), "{stderr}");
}
