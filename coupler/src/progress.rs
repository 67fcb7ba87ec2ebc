//! Progress bar on a terminal (steps, simulated time, ETA); silent when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

pub struct Progress {
    bar: Option<ProgressBar>,
    dt: f64,
}

impl Progress {
    pub fn new(enabled: bool, start: u64, steps: u64, dt: f64) -> Progress {
        let bar = (enabled && std::io::stderr().is_terminal()).then(|| {
            let bar = ProgressBar::new(steps);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:40.cyan/blue} {pos}/{len} steps  t = {msg}  {per_sec}  ETA {eta}",
                )
                .expect("valid template"),
            );
            bar.set_position(start);
            bar
        });
        Progress { bar, dt }
    }

    pub fn set(&self, step: u64) {
        if let Some(b) = &self.bar {
            if step % 50 == 0 {
                b.set_position(step);
                b.set_message(format!("{:.3e} s", step as f64 * self.dt));
            }
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
