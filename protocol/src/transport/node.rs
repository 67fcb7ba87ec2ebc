//! The iceoryx2 configuration and node of one run.
//!
//! Every process of a run builds its configuration here: the defaults of the crate (never a
//! user's or system-wide iceoryx2 config file, so a run does not depend on the machine) with
//! `global.prefix` set to the [`RunPrefix`]. iceoryx2 then puts the prefix on every
//! shared-memory segment and file it creates, which is what isolates concurrent runs and lets
//! [`super::cleanup_prefix`] remove everything a run left.

use super::Ipc;
use crate::naming::RunPrefix;
use iceoryx2::node::Node;
use iceoryx2::prelude::*;

/// The file-name prefix iceoryx2 puts on everything of the run: the run prefix and a `-`.
/// iceoryx2 appends its own names directly; the `-` (not allowed in a [`RunPrefix`]) keeps run
/// `x_1` from matching the files of run `x_10`.
pub fn iceoryx_prefix(prefix: &RunPrefix) -> String {
    format!("{}-", prefix.as_str())
}

/// The iceoryx2 configuration of the run with `prefix`.
pub fn run_config(prefix: &RunPrefix) -> Result<Config, String> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(iceoryx_prefix(prefix).as_bytes())
        .map_err(|e| format!("run prefix '{prefix}' is not a valid file name: {e:?}"))?;
    Ok(config)
}

/// Creates a node named `name` under the run's configuration. Signal handling is disabled:
/// iceoryx2 would otherwise catch SIGINT/SIGTERM, and a participant must die on them.
/// iceoryx2's own log output is limited to fatal errors unless `IOX2_LOG_LEVEL` says otherwise
/// (our errors carry their own messages).
pub fn create_node(prefix: &RunPrefix, name: &str) -> Result<Node<Ipc>, String> {
    set_log_level_from_env_or(LogLevel::Fatal);
    let config = run_config(prefix)?;
    let node_name =
        NodeName::new(name).map_err(|e| format!("invalid node name '{name}': {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| format!("cannot create iceoryx2 node '{name}' for run {prefix}: {e:?}"))
}
