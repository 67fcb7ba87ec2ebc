//! `.pvd` collection: the list of (time, file) pairs ParaView opens as one time series.
//!
//! The collection is rewritten atomically after every [`PvdSeries::add`], so a run stopped at
//! any moment leaves a valid series of the frames written so far.

use super::xml::{escape_attr, invalid};
use crate::output::{format_f64, write_atomic};
use std::io;
use std::path::{Path, PathBuf};

/// One data set of the series.
#[derive(Debug, Clone, PartialEq)]
pub struct PvdEntry {
    /// Simulated time [s].
    pub time: f64,
    /// Part index: several files at the same time step (e.g. fluid 0, walls 1).
    pub part: u32,
    /// File name relative to the folder of the `.pvd` file.
    pub file: String,
}

/// A `.pvd` file and the entries it lists.
#[derive(Debug, Clone)]
pub struct PvdSeries {
    path: PathBuf,
    entries: Vec<PvdEntry>,
}

impl PvdSeries {
    /// A new, empty series to be written at `path` (nothing is written before the first add).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            entries: Vec::new(),
        }
    }

    /// Read a series written by this module (to continue it after a resume).
    pub fn load(path: impl Into<PathBuf>) -> io::Result<Self> {
        let path = path.into();
        let text = std::fs::read_to_string(&path)?;
        let mut entries = Vec::new();
        for (lineno, line) in text.lines().enumerate() {
            let line = line.trim();
            if !line.starts_with("<DataSet ") {
                continue;
            }
            let bad = |what: &str| {
                invalid(format!(
                    "{} line {}: {what} in `{line}`",
                    path.display(),
                    lineno + 1
                ))
            };
            let time = attr(line, "timestep")
                .and_then(|s| s.parse::<f64>().ok())
                .ok_or_else(|| bad("missing or bad timestep"))?;
            let part = attr(line, "part")
                .map(|s| s.parse::<u32>().map_err(|_| bad("bad part")))
                .transpose()?
                .unwrap_or(0);
            let file = attr(line, "file").ok_or_else(|| bad("missing file"))?;
            entries.push(PvdEntry {
                time,
                part,
                file: unescape(&file),
            });
        }
        Ok(Self { path, entries })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Add the file `file` (relative to the `.pvd`'s folder) at `time`, part 0, and rewrite the
    /// collection.
    pub fn add(&mut self, time: f64, file: &str) -> io::Result<()> {
        self.add_part(time, 0, file)
    }

    /// Add `file` as part `part` of the time step `time` and rewrite the collection.
    pub fn add_part(&mut self, time: f64, part: u32, file: &str) -> io::Result<()> {
        if !time.is_finite() {
            return Err(invalid(format!(
                "pvd entry `{file}`: time {time} is not finite"
            )));
        }
        self.entries.push(PvdEntry {
            time,
            part,
            file: file.to_string(),
        });
        let written = self.write();
        if written.is_err() {
            self.entries.pop();
        }
        written
    }

    /// Drop the entries after `time` (a resumed run rewrites them) and rewrite the collection.
    pub fn truncate_after(&mut self, time: f64) -> io::Result<()> {
        self.entries.retain(|e| e.time <= time);
        self.write()
    }

    /// Write the collection file now.
    pub fn write(&self) -> io::Result<()> {
        let mut out = String::with_capacity(128 + 96 * self.entries.len());
        out.push_str("<?xml version=\"1.0\"?>\n");
        out.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
        out.push_str("  <Collection>\n");
        for e in &self.entries {
            out.push_str(&format!(
                "    <DataSet timestep=\"{}\" group=\"\" part=\"{}\" file=\"{}\"/>\n",
                format_f64(e.time),
                e.part,
                escape_attr(&e.file)
            ));
        }
        out.push_str("  </Collection>\n</VTKFile>\n");
        write_atomic(&self.path, |w| w.write_all(out.as_bytes()))
    }
}

/// Value of `name="…"` in one XML tag line.
fn attr(line: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = line.find(&key)? + key.len();
    let len = line[start..].find('"')?;
    Some(line[start..start + len].to_string())
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}
