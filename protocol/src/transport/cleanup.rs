//! Removal of everything iceoryx2 left behind for one run.
//!
//! Where iceoryx2 0.10 puts a run's files (checked on Linux), all names starting with the
//! run's iceoryx2 prefix ([`super::node::iceoryx_prefix`]):
//! - `/dev/shm/`: data segments, connections, dynamic service state, event management, and the
//!   `…global_mgmt` file that survives even a clean exit;
//! - `<root>/` (`/tmp/iceoryx2/`): event sockets; `<root>/services/`: static service configs;
//!   `<root>/nodes/`: node monitors and their locks, and inside `<root>/nodes/<node id>/` the
//!   node's details and service/port tags (the directory itself carries no prefix).
//!
//! A crashed process leaves all of these. [`cleanup_prefix`] first lets iceoryx2 remove the
//! resources of dead nodes (which also detaches them from services still in use), then deletes
//! whatever still carries the prefix.

use super::node::{iceoryx_prefix, run_config};
use super::Ipc;
use crate::naming::RunPrefix;
use iceoryx2::node::{Node, NodeState};
use iceoryx2::prelude::CallbackProgression;
use std::path::{Path, PathBuf};

/// Directory of POSIX shared memory on Linux.
const SHM_DIR: &str = "/dev/shm";

fn root_dir(prefix: &RunPrefix) -> Option<PathBuf> {
    let config = run_config(prefix).ok()?;
    Some(PathBuf::from(config.global.root_path().to_string()))
}

/// Files of the run directly in `dir`.
fn prefixed_in(dir: &Path, p: &str, out: &mut Vec<PathBuf>) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(p) {
                out.push(e.path());
            }
        }
    }
}

/// Everything of the run still present (files; directories are not listed).
pub fn leftovers(prefix: &RunPrefix) -> Vec<PathBuf> {
    let p = iceoryx_prefix(prefix);
    let mut out = Vec::new();
    prefixed_in(Path::new(SHM_DIR), &p, &mut out);
    if let Some(root) = root_dir(prefix) {
        prefixed_in(&root, &p, &mut out);
        prefixed_in(&root.join("services"), &p, &mut out);
        let nodes = root.join("nodes");
        prefixed_in(&nodes, &p, &mut out);
        if let Ok(entries) = std::fs::read_dir(&nodes) {
            for e in entries.flatten() {
                if e.file_type().is_ok_and(|t| t.is_dir()) {
                    prefixed_in(&e.path(), &p, &mut out);
                }
            }
        }
    }
    out
}

/// Removes the resources of dead nodes of the run through iceoryx2. Returns how many nodes were
/// cleaned.
pub fn cleanup_dead_nodes(prefix: &RunPrefix) -> usize {
    let Ok(config) = run_config(prefix) else {
        return 0;
    };
    let mut dead = Vec::new();
    let _ = Node::<Ipc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    });
    dead.into_iter()
        .filter(|view| view.clone().try_remove_stale_resources().is_ok())
        .count()
}

/// Removes everything iceoryx2 left for the run: dead nodes first (through iceoryx2), then
/// every file that carries the run's prefix, and node directories left empty. Call it when no
/// process of the run uses its services any more (end of a run, clean or failed; test guards).
/// Returns the number of files deleted; `Err` lists what could not be deleted.
pub fn cleanup_prefix(prefix: &RunPrefix) -> Result<usize, String> {
    cleanup_dead_nodes(prefix);
    let files = leftovers(prefix);
    let mut failed = Vec::new();
    let mut removed = 0;
    let mut dirs = Vec::new();
    for f in &files {
        match std::fs::remove_file(f) {
            Ok(()) => removed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => failed.push(format!("{}: {e}", f.display())),
        }
        if let Some(parent) = f.parent() {
            if parent.parent().and_then(|g| g.file_name()) == Some("nodes".as_ref()) {
                dirs.push(parent.to_path_buf());
            }
        }
    }
    dirs.sort();
    dirs.dedup();
    for d in dirs {
        // Only succeeds when empty: other runs' files keep the directory alive.
        let _ = std::fs::remove_dir(d);
    }
    if failed.is_empty() {
        Ok(removed)
    } else {
        Err(format!(
            "could not remove {} file(s) of run {prefix}: {}",
            failed.len(),
            failed.join("; ")
        ))
    }
}

/// Whether any process of the run still has a live iceoryx2 node.
pub fn any_node_alive(prefix: &RunPrefix) -> bool {
    let Ok(config) = run_config(prefix) else {
        return false;
    };
    let mut alive = false;
    let _ = Node::<Ipc>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            alive = true;
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    alive
}

/// For the last process of a run whose coupler is gone: if no live node of the run remains
/// (call it after dropping your own link), removes everything of the run ([`cleanup_prefix`])
/// and returns `Ok(true)`; otherwise leaves it to whoever is still alive and returns
/// `Ok(false)`. Two processes calling this at once is harmless: each drops its node before
/// looking, so the later one sees none alive, and removal is idempotent.
pub fn cleanup_if_abandoned(prefix: &RunPrefix) -> Result<bool, String> {
    if any_node_alive(prefix) {
        return Ok(false);
    }
    cleanup_prefix(prefix).map(|_| true)
}
