//! A small CSV writer for `history.csv` and `bench.csv`.
//!
//! The header is written once; every row is flushed to the file as soon as it is written, so a
//! run that fails (or is killed) keeps every row it produced. Numbers are printed with
//! [`format_f64`](crate::output::format_f64): the shortest text that parses back to the same
//! bits. Strings are quoted per RFC 4180 when they contain a comma, a quote or a line break.

use crate::output::format_f64;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// One value of a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell<'a> {
    Num(f64),
    Int(i64),
    Text(&'a str),
}

impl From<f64> for Cell<'_> {
    fn from(v: f64) -> Self {
        Cell::Num(v)
    }
}
impl From<i64> for Cell<'_> {
    fn from(v: i64) -> Self {
        Cell::Int(v)
    }
}
impl From<u64> for Cell<'_> {
    fn from(v: u64) -> Self {
        Cell::Int(v as i64)
    }
}
impl From<usize> for Cell<'_> {
    fn from(v: usize) -> Self {
        Cell::Int(v as i64)
    }
}
impl<'a> From<&'a str> for Cell<'a> {
    fn from(v: &'a str) -> Self {
        Cell::Text(v)
    }
}
impl<'a> From<&'a String> for Cell<'a> {
    fn from(v: &'a String) -> Self {
        Cell::Text(v)
    }
}

/// An open CSV file with a fixed set of columns.
#[derive(Debug)]
pub struct CsvWriter {
    path: PathBuf,
    columns: usize,
    out: BufWriter<File>,
    line: String,
}

impl CsvWriter {
    /// Create (or truncate) `path` and write the header line.
    pub fn create(path: &Path, header: &[&str]) -> io::Result<Self> {
        check_header(path, header)?;
        let file = File::create(path)?;
        let mut w = Self::with_file(path, header.len(), file);
        w.line = header
            .iter()
            .map(|h| quote(h))
            .collect::<Vec<_>>()
            .join(",");
        w.finish_line()?;
        Ok(w)
    }

    /// Continue an existing file (a resumed run): keep the header and the rows whose first
    /// column (the time) is ≤ `keep_until`, drop later rows and a torn last line, then append.
    /// A missing or empty file is created with the header. A file with another header is an
    /// error (the columns would not line up).
    pub fn resume(path: &Path, header: &[&str], keep_until: f64) -> io::Result<Self> {
        check_header(path, header)?;
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(e),
        };
        if text.is_empty() {
            return Self::create(path, header);
        }
        let expected: String = header
            .iter()
            .map(|h| quote(h))
            .collect::<Vec<_>>()
            .join(",");
        let mut lines = text.split_inclusive('\n');
        let first = lines.next().unwrap_or("");
        if first.trim_end_matches(['\n', '\r']) != expected {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "{}: header `{}` differs from the expected `{expected}`",
                    path.display(),
                    first.trim_end()
                ),
            ));
        }
        let mut kept = String::from(first);
        for line in lines {
            if !line.ends_with('\n') {
                break; // torn by an interruption
            }
            let t = line.split(',').next().unwrap_or("").trim().parse::<f64>();
            match t {
                Ok(t) if t <= keep_until => kept.push_str(line),
                _ => break,
            }
        }
        crate::output::write_atomic(path, |w| w.write_all(kept.as_bytes()))?;
        let file = OpenOptions::new().append(true).open(path)?;
        Ok(Self::with_file(path, header.len(), file))
    }

    fn with_file(path: &Path, columns: usize, file: File) -> Self {
        Self {
            path: path.to_path_buf(),
            columns,
            out: BufWriter::new(file),
            line: String::new(),
        }
    }

    /// Write one row and flush it. The row must have as many values as the header.
    pub fn row(&mut self, cells: &[Cell<'_>]) -> io::Result<()> {
        self.check_len(cells.len())?;
        self.line.clear();
        for (i, c) in cells.iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            match *c {
                Cell::Num(v) => self.line.push_str(&format_f64(v)),
                Cell::Int(v) => self.line.push_str(&v.to_string()),
                Cell::Text(s) => self.line.push_str(&quote(s)),
            }
        }
        self.finish_line()
    }

    /// Write a row of numbers only and flush it.
    pub fn row_f64(&mut self, values: &[f64]) -> io::Result<()> {
        self.check_len(values.len())?;
        self.line.clear();
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            self.line.push_str(&format_f64(*v));
        }
        self.finish_line()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn check_len(&self, n: usize) -> io::Result<()> {
        if n == self.columns {
            return Ok(());
        }
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "{}: row has {n} values, the header has {} columns",
                self.path.display(),
                self.columns
            ),
        ))
    }

    fn finish_line(&mut self) -> io::Result<()> {
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.out.flush()
    }
}

fn check_header(path: &Path, header: &[&str]) -> io::Result<()> {
    if header.is_empty() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}: a CSV header needs at least one column", path.display()),
        ));
    }
    Ok(())
}

/// RFC 4180 quoting: only when needed, doubling inner quotes.
fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("output-csv-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn rows_are_on_disk_before_the_writer_is_dropped() {
        let dir = scratch("flush");
        let path = dir.join("history.csv");
        let mut w = CsvWriter::create(&path, &["time", "p_mean", "note"]).unwrap();
        let t = 1.0 / 3.0;
        w.row(&[t.into(), 101325.0.into(), "a, \"b\"".into()])
            .unwrap();
        w.row(&[2.5e-7.into(), f64::NAN.into(), 42i64.into()])
            .unwrap();
        // Read while `w` is still alive: flushed per row.
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "time,p_mean,note");
        assert_eq!(lines[1], format!("{t},101325,\"a, \"\"b\"\"\""));
        assert_eq!(lines[2], "2.5e-7,NaN,42");
        let back: f64 = lines[1].split(',').next().unwrap().parse().unwrap();
        assert_eq!(back.to_bits(), t.to_bits());
        let e = w.row_f64(&[1.0]).unwrap_err();
        assert!(e.to_string().contains("3 columns"), "{e}");
        drop(w);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn resume_keeps_rows_up_to_the_checkpoint_and_drops_a_torn_line() {
        let dir = scratch("resume");
        let path = dir.join("history.csv");
        let mut w = CsvWriter::create(&path, &["time", "x"]).unwrap();
        for i in 0..5 {
            w.row_f64(&[i as f64 * 0.1, i as f64]).unwrap();
        }
        drop(w);
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"0.5,5").unwrap(); // torn last line
        drop(f);
        let mut w = CsvWriter::resume(&path, &["time", "x"], 0.25).unwrap();
        w.row_f64(&[0.3, 33.0]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "time,x\n0,0\n0.1,1\n0.2,2\n0.3,33\n");
        assert!(CsvWriter::resume(&path, &["time", "y"], 1.0).is_err());
        assert!(CsvWriter::create(&path, &[]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
