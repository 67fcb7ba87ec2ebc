//! Helpers of the tests that drive the real binaries (`coupler`, `fluid-proc`, `struct-proc`
//! in `target/<profile>/`): locating them, a scratch folder per test, a started coupler with
//! its log, its participant processes found through `/proc`, and the run's files in
//! `/dev/shm` and iceoryx2's directory found by the coupler's pid (its service prefixes are
//! `fsi_<pid in hex>_…`, see [`protocol::naming::RunPrefix::unique`]).

use protocol::naming::RunPrefix;
use protocol::transport::{cleanup_prefix, leftovers};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// `target/<profile>/`: the test executable is `target/<profile>/deps/<test>-<hash>`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("test executable has a folder");
    if deps.ends_with("deps") {
        deps.parent().expect("deps has a parent").to_path_buf()
    } else {
        deps.to_path_buf()
    }
}

/// A program of the workspace next to the test executable; panics with the command that
/// builds it when it is missing.
pub fn program(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(
        p.is_file(),
        "{} is missing: build the workspace first (cargo build --release --workspace --all-targets)",
        p.display()
    );
    p
}

/// A fresh folder below the system temp folder, removed on drop unless the test failed (then
/// kept for inspection and its path printed).
pub struct Scratch {
    pub dir: PathBuf,
}

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "fsi-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch folder");
        Scratch { dir }
    }

    pub fn path(&self, rel: &str) -> PathBuf {
        self.dir.join(rel)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept {} for inspection", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// iceoryx2's root folder with the default configuration on Linux.
const ICEORYX_ROOT: &str = "/tmp/iceoryx2";

/// Every entry whose name starts with `start` in `/dev/shm`, iceoryx2's root folder, its
/// `services/` and `nodes/` and each `nodes/<id>/` folder.
pub fn ipc_entries(start: &str) -> BTreeSet<PathBuf> {
    let mut dirs = vec![
        PathBuf::from("/dev/shm"),
        PathBuf::from(ICEORYX_ROOT),
        Path::new(ICEORYX_ROOT).join("services"),
        Path::new(ICEORYX_ROOT).join("nodes"),
    ];
    if let Ok(rd) = std::fs::read_dir(Path::new(ICEORYX_ROOT).join("nodes")) {
        for e in rd.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(e.path());
            }
        }
    }
    let mut out = BTreeSet::new();
    for d in dirs {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                if e.file_name().to_string_lossy().starts_with(start) {
                    out.insert(e.path());
                }
            }
        }
    }
    out
}

/// The service prefixes the process `pid` created (from the names of its files).
pub fn prefixes_of_pid(pid: u32) -> Vec<RunPrefix> {
    let start = format!("fsi_{pid:x}_");
    let mut out: Vec<String> = ipc_entries(&start)
        .iter()
        .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
        .filter_map(|f| f.split('-').next().map(str::to_string))
        .collect();
    out.sort();
    out.dedup();
    out.iter()
        .filter_map(|s| RunPrefix::parse(s).ok())
        .collect()
}

/// One line of `/proc/<pid>/stat`: (command name, state, parent pid).
pub fn proc_stat(pid: u32) -> Option<(String, char, u32)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let open = s.find('(')?;
    let close = s.rfind(')')?;
    let comm = s[open + 1..close].to_string();
    let mut rest = s[close + 1..].split_whitespace();
    let state = rest.next()?.chars().next()?;
    let ppid = rest.next()?.parse().ok()?;
    Some((comm, state, ppid))
}

/// Whether `pid` is a running (not zombie) process.
pub fn running(pid: u32) -> bool {
    matches!(proc_stat(pid), Some((_, s, _)) if s != 'Z' && s != 'X')
}

/// The child processes of `pid`: (pid, command name).
pub fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir("/proc") {
        for e in rd.flatten() {
            let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
                continue;
            };
            if let Some((comm, _, ppid)) = proc_stat(p) {
                if ppid == pid {
                    out.push((p, comm));
                }
            }
        }
    }
    out.sort();
    out
}

/// Sends `sig` to `pid`.
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) has no memory-safety preconditions; the callers pass pids of processes
    // they started (or whose parent they started) and have not reaped.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// Makes this test process the reaper of orphaned descendants (so a participant whose coupler
/// died becomes our child and can be waited for with [`wait_orphan`]).
pub fn become_subreaper() {
    // SAFETY: prctl(PR_SET_CHILD_SUBREAPER) only changes who adopts our orphans.
    let r = unsafe { libc::prctl(libc::PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) };
    assert_eq!(r, 0, "cannot become a child subreaper");
}

/// Waits for the exit of an adopted orphan `pid` (needs [`become_subreaper`]); its wait status,
/// or None after `limit`.
pub fn wait_orphan(pid: u32, limit: Duration) -> Option<i32> {
    let start = Instant::now();
    loop {
        let mut status = 0;
        // SAFETY: non-blocking waitpid of one pid.
        let r = unsafe { libc::waitpid(pid as libc::pid_t, &mut status, libc::WNOHANG) };
        if r == pid as libc::pid_t {
            return Some(status);
        }
        if r < 0 {
            // Not our child (reaped by someone else): gone if it no longer runs.
            if !running(pid) {
                return Some(0);
            }
        }
        if start.elapsed() >= limit {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A small deterministic-from-a-seed generator (xorshift64*) for random fault times; the seed
/// is printed so that a failure can be replayed.
pub struct Rng(u64);

impl Rng {
    /// Seed from `FSI_TEST_SEED` or the clock.
    pub fn from_env_or_clock(what: &str) -> Rng {
        let seed = std::env::var("FSI_TEST_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| {
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(1)
            });
        eprintln!("{what}: FSI_TEST_SEED={seed}");
        Rng(seed | 1)
    }

    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo).max(1)
    }
}

/// A started `coupler` with stdout and stderr going to files (a pipe nobody reads could block
/// it). On drop: the coupler and every process it started are killed (SIGCONT first, for a
/// stopped one) and reaped, and the files of its runs are removed from `/dev/shm` and
/// iceoryx2's folder.
pub struct CouplerProc {
    pub child: Child,
    pub pid: u32,
    stdout: PathBuf,
    stderr: PathBuf,
    status: Option<ExitStatus>,
    /// Participants seen while it ran (pid, name), for the cleanup.
    seen: Vec<(u32, String)>,
}

impl CouplerProc {
    /// Starts `coupler args…` with logs `<log_dir>/<tag>.stdout|.stderr`.
    pub fn spawn(args: &[&str], log_dir: &Path, tag: &str) -> CouplerProc {
        CouplerProc::spawn_in(args, Path::new("."), log_dir, tag)
    }

    /// [`CouplerProc::spawn`] in the working folder `cwd`.
    pub fn spawn_in(args: &[&str], cwd: &Path, log_dir: &Path, tag: &str) -> CouplerProc {
        let stdout = log_dir.join(format!("{tag}.stdout"));
        let stderr = log_dir.join(format!("{tag}.stderr"));
        let child = Command::new(program("coupler"))
            .args(args)
            .current_dir(cwd)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout).expect("log file"))
            .stderr(std::fs::File::create(&stderr).expect("log file"))
            .spawn()
            .expect("start coupler");
        let pid = child.id();
        CouplerProc {
            child,
            pid,
            stdout,
            stderr,
            status: None,
            seen: Vec::new(),
        }
    }

    /// Runs `coupler args…` to its end (at most `limit`): (status, stdout, stderr).
    pub fn run(
        args: &[&str],
        log_dir: &Path,
        tag: &str,
        limit: Duration,
    ) -> (ExitStatus, String, String) {
        let mut c = CouplerProc::spawn(args, log_dir, tag);
        let status = c
            .wait_exit(limit)
            .unwrap_or_else(|| panic!("coupler {args:?} still running after {limit:?}"));
        (status, c.stdout(), c.stderr())
    }

    /// The exit status, or None if it still runs after `limit`.
    pub fn wait_exit(&mut self, limit: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            if self.status.is_none() {
                self.note_children();
                if let Ok(Some(s)) = self.child.try_wait() {
                    self.status = Some(s);
                }
            }
            if self.status.is_some() || start.elapsed() >= limit {
                return self.status;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    pub fn exited(&mut self) -> bool {
        self.wait_exit(Duration::ZERO).is_some()
    }

    fn note_children(&mut self) {
        for c in children_of(self.pid) {
            if !self.seen.contains(&c) {
                self.seen.push(c);
            }
        }
    }

    /// Waits until the coupler has a child called `name` (e.g. "fluid-proc"); its pid.
    pub fn participant(&mut self, name: &str, limit: Duration) -> u32 {
        let start = Instant::now();
        loop {
            self.note_children();
            if let Some((pid, _)) = children_of(self.pid).into_iter().find(|(_, n)| n == name) {
                return pid;
            }
            assert!(
                !self.exited(),
                "coupler exited before starting {name}: {}",
                self.stderr()
            );
            assert!(start.elapsed() < limit, "no {name} after {limit:?}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The participants seen so far (pid, name).
    pub fn seen(&self) -> &[(u32, String)] {
        &self.seen
    }

    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.stdout).unwrap_or_default()
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Files of this coupler's runs still in `/dev/shm` and iceoryx2's folder.
    pub fn ipc_leftovers(&self) -> BTreeSet<PathBuf> {
        ipc_entries(&format!("fsi_{:x}_", self.pid))
    }

    /// Removes the files of this coupler's runs (for the cleanup after a check).
    pub fn remove_ipc_files(&self) {
        for p in prefixes_of_pid(self.pid) {
            let _ = cleanup_prefix(&p);
            for f in leftovers(&p) {
                let _ = std::fs::remove_file(f);
            }
        }
        for f in self.ipc_leftovers() {
            let _ = std::fs::remove_file(f);
        }
    }
}

impl Drop for CouplerProc {
    fn drop(&mut self) {
        if !self.exited() {
            signal(self.pid, libc::SIGKILL);
            let _ = self.child.wait();
        }
        for (pid, _) in &self.seen {
            if running(*pid) {
                signal(*pid, libc::SIGCONT);
                signal(*pid, libc::SIGKILL);
            }
            // Reap it if it was adopted by this process (subreaper); harmless otherwise.
            let mut status = 0;
            // SAFETY: non-blocking waitpid of one pid.
            unsafe { libc::waitpid(*pid as libc::pid_t, &mut status, libc::WNOHANG) };
        }
        self.remove_ipc_files();
    }
}

/// `summary.json` of a run folder.
pub fn read_summary(dir: &Path) -> serde_json::Value {
    let p = dir.join("summary.json");
    let s = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: {e}\n{s}", p.display()))
}

/// The lines of `history.csv` of a run folder (header first).
pub fn history_lines(dir: &Path) -> Vec<String> {
    let p = dir.join("history.csv");
    std::fs::read_to_string(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .lines()
        .map(str::to_string)
        .collect()
}

/// Waits until `path` exists (e.g. a run's history.csv, created once setup is done).
pub fn wait_for_file(path: &Path, limit: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if path.exists() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    path.exists()
}

/// The scene of the fault and resume tests: the paper scene (every omitted section takes its
/// values) with half its time step, so that the few hundred steps the tests run stay well
/// inside the stable range whatever the tuning of the shipped scene.
pub const TEST_SCENE: &str = "name = \"reliability\"\n\n[run]\ndt = 5.0e-7\n";

/// Writes [`TEST_SCENE`] as `<dir>/reliability.toml`; its path.
pub fn write_test_scene(dir: &Path) -> PathBuf {
    let p = dir.join("reliability.toml");
    std::fs::write(&p, TEST_SCENE).expect("write the test scene");
    p
}

/// A scene text with the value lines of some keys replaced: every line whose key (the text
/// before `=`, trimmed) is in `lines` becomes the given line, e.g. `("thickness",
/// "thickness = 15.0e-6")`; the other lines stay (for variants of a shipped scene).
pub fn with_lines(scene: &str, lines: &[(&str, &str)]) -> String {
    let mut text = String::new();
    for line in scene.lines() {
        let key = line.split('=').next().unwrap_or("").trim();
        let new = lines.iter().find(|(k, _)| *k == key).map(|(_, l)| *l);
        text.push_str(new.unwrap_or(line));
        text.push('\n');
    }
    text
}
