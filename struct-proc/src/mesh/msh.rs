//! Gmsh ASCII mesh reader, formats 2.2 and 4.1 (triangles only).
//!
//! Triangles (element type 2) make the membrane; nodes used by no triangle are dropped. Nodes
//! of any element (points, lines, triangles) in the physical group chosen by [`FixedGroup`]
//! (by default the group named `"fixed"`) are fixed.

use super::MeshError;
use protocol::geometry::TriMesh;
use std::collections::HashMap;

/// Which physical group marks the fixed nodes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FixedGroup {
    /// The group of this name (`$PhysicalNames`); no fixed nodes if the file has none.
    Name(String),
    /// The group of this physical tag.
    Tag(i64),
}

/// Reads a Gmsh ASCII file (v2.2 or v4.1); the group named `"fixed"` marks fixed nodes.
pub fn read_msh(path: &std::path::Path) -> Result<TriMesh, MeshError> {
    read_msh_with(path, &FixedGroup::Name("fixed".into()))
}

/// Reads a Gmsh ASCII file (v2.2 or v4.1) with the fixed nodes given by `fixed`.
pub fn read_msh_with(path: &std::path::Path, fixed: &FixedGroup) -> Result<TriMesh, MeshError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| MeshError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse_msh(&text, &file, fixed)
}

/// Line cursor that reports errors with the file name and line number.
struct Lines<'a> {
    file: &'a str,
    lines: Vec<&'a str>,
    at: usize,
}

impl<'a> Lines<'a> {
    fn err(&self, line: usize, message: impl Into<String>) -> MeshError {
        MeshError::Parse {
            file: self.file.to_string(),
            line,
            message: message.into(),
        }
    }
    /// Next non-empty line and its 1-based number.
    fn next(&mut self, what: &str) -> Result<(usize, &'a str), MeshError> {
        while self.at < self.lines.len() {
            let l = self.lines[self.at].trim();
            self.at += 1;
            if !l.is_empty() {
                return Ok((self.at, l));
            }
        }
        Err(self.err(
            self.lines.len(),
            format!("unexpected end of file, expected {what}"),
        ))
    }
    fn numbers<T: std::str::FromStr>(
        &mut self,
        what: &str,
        min: usize,
    ) -> Result<(usize, Vec<T>), MeshError> {
        let (n, l) = self.next(what)?;
        let v: Result<Vec<T>, _> = l.split_whitespace().map(str::parse::<T>).collect();
        match v {
            Ok(v) if v.len() >= min => Ok((n, v)),
            Ok(v) => Err(self.err(
                n,
                format!(
                    "expected {what} ({min} numbers), found {} in {l:?}",
                    v.len()
                ),
            )),
            Err(_) => Err(self.err(n, format!("expected {what}, found {l:?}"))),
        }
    }
    fn expect(&mut self, tag: &str) -> Result<(), MeshError> {
        let (n, l) = self.next(tag)?;
        if l != tag {
            return Err(self.err(n, format!("expected {tag}, found {l:?}")));
        }
        Ok(())
    }
    fn skip_to_end(&mut self, section: &str) -> Result<(), MeshError> {
        let end = format!("$End{}", &section[1..]);
        loop {
            let (_, l) = self.next(&end)?;
            if l == end {
                return Ok(());
            }
        }
    }
}

/// Nodes, triangles and fixed-node tags collected from the file (node tags as in the file).
#[derive(Default)]
struct Raw {
    nodes: Vec<(u64, [f64; 3], usize)>,
    triangles: Vec<([u64; 3], usize)>,
    fixed_tags: Vec<u64>,
}

fn parse_msh(text: &str, file: &str, fixed: &FixedGroup) -> Result<TriMesh, MeshError> {
    let mut c = Lines {
        file,
        lines: text.lines().collect(),
        at: 0,
    };
    c.expect("$MeshFormat")?;
    let (n, l) = c.next("the format line")?;
    let version = l.split_whitespace().next().unwrap_or("");
    let v4 = match version {
        "2.2" | "2.1" | "2" | "2.0" => false,
        "4.1" => true,
        _ => {
            return Err(c.err(
                n,
                format!("unsupported Gmsh format version {version:?} (supported: 2.2, 4.1)"),
            ))
        }
    };
    if l.split_whitespace().nth(1) != Some("0") {
        return Err(c.err(n, "binary Gmsh files are not supported (use ASCII)"));
    }
    c.expect("$EndMeshFormat")?;
    let mut names: Vec<(i64, String)> = Vec::new();
    // Physical tags of each (dim, entity) (v4 only).
    let mut entity_phys: HashMap<(i64, i64), Vec<i64>> = HashMap::new();
    let mut raw = Raw::default();
    let mut elements_line_tags: Vec<(Vec<u64>, Vec<i64>)> = Vec::new();
    while c.at < c.lines.len() {
        let (n, l) = match c.next("a section") {
            Ok(x) => x,
            Err(_) => break,
        };
        match l {
            "$PhysicalNames" => {
                let (_, cnt) = c.numbers::<usize>("the number of physical names", 1)?;
                for _ in 0..cnt[0] {
                    let (n, l) = c.next("a physical name")?;
                    let mut it = l.split_whitespace();
                    let _dim = it.next();
                    let tag: i64 = it
                        .next()
                        .and_then(|s| s.parse().ok())
                        .ok_or_else(|| c.err(n, format!("bad physical name line {l:?}")))?;
                    let name = l
                        .split('"')
                        .nth(1)
                        .ok_or_else(|| c.err(n, format!("physical name not quoted in {l:?}")))?;
                    names.push((tag, name.to_string()));
                }
                c.expect("$EndPhysicalNames")?;
            }
            "$Entities" if v4 => {
                let (_, cnt) = c.numbers::<usize>("entity counts", 4)?;
                for dim in 0..4 {
                    for _ in 0..cnt[dim] {
                        let (n, l) = c.next("an entity")?;
                        let f: Vec<f64> = l
                            .split_whitespace()
                            .map(|s| s.parse::<f64>())
                            .collect::<Result<_, _>>()
                            .map_err(|_| c.err(n, format!("bad entity line {l:?}")))?;
                        let at = if dim == 0 { 4 } else { 7 };
                        if f.len() <= at {
                            return Err(c.err(n, format!("entity line too short: {l:?}")));
                        }
                        let np = f[at] as usize;
                        if f.len() < at + 1 + np {
                            return Err(c.err(n, format!("entity line too short: {l:?}")));
                        }
                        let tags = f[at + 1..at + 1 + np].iter().map(|&t| t as i64).collect();
                        entity_phys.insert((dim as i64, f[0] as i64), tags);
                    }
                }
                c.expect("$EndEntities")?;
            }
            "$Nodes" if !v4 => {
                let (_, cnt) = c.numbers::<usize>("the number of nodes", 1)?;
                for _ in 0..cnt[0] {
                    let (n, v) = c.numbers::<f64>("a node: tag x y z", 4)?;
                    raw.nodes.push((v[0] as u64, [v[1], v[2], v[3]], n));
                }
                c.expect("$EndNodes")?;
            }
            "$Nodes" => {
                let (_, h) = c.numbers::<usize>("node block counts", 4)?;
                for _ in 0..h[0] {
                    let (_, b) = c.numbers::<i64>("a node block header", 4)?;
                    let count = b[3] as usize;
                    let mut tags = Vec::with_capacity(count);
                    for _ in 0..count {
                        let (_, t) = c.numbers::<u64>("a node tag", 1)?;
                        tags.push(t[0]);
                    }
                    for &t in &tags {
                        let (n, v) = c.numbers::<f64>("node coordinates x y z", 3)?;
                        raw.nodes.push((t, [v[0], v[1], v[2]], n));
                    }
                }
                c.expect("$EndNodes")?;
            }
            "$Elements" if !v4 => {
                let (_, cnt) = c.numbers::<usize>("the number of elements", 1)?;
                for _ in 0..cnt[0] {
                    let (n, v) = c.numbers::<i64>("an element", 3)?;
                    let (ty, ntags) = (v[1], v[2] as usize);
                    if v.len() < 3 + ntags {
                        return Err(c.err(n, "element line shorter than its tag count"));
                    }
                    let nodes: Vec<u64> = v[3 + ntags..].iter().map(|&x| x as u64).collect();
                    let phys = if ntags > 0 { vec![v[3]] } else { vec![] };
                    if ty == 2 {
                        if nodes.len() != 3 {
                            return Err(c.err(n, "a triangle needs 3 nodes"));
                        }
                        raw.triangles.push(([nodes[0], nodes[1], nodes[2]], n));
                    }
                    elements_line_tags.push((nodes, phys));
                }
                c.expect("$EndElements")?;
            }
            "$Elements" => {
                let (_, h) = c.numbers::<usize>("element block counts", 4)?;
                for _ in 0..h[0] {
                    let (_, b) = c.numbers::<i64>("an element block header", 4)?;
                    let (dim, ent, ty, count) = (b[0], b[1], b[2], b[3] as usize);
                    let phys = entity_phys.get(&(dim, ent)).cloned().unwrap_or_default();
                    for _ in 0..count {
                        let (n, v) = c.numbers::<u64>("an element: tag nodes…", 2)?;
                        let nodes = v[1..].to_vec();
                        if ty == 2 {
                            if nodes.len() != 3 {
                                return Err(c.err(n, "a triangle needs 3 nodes"));
                            }
                            raw.triangles.push(([nodes[0], nodes[1], nodes[2]], n));
                        }
                        elements_line_tags.push((nodes, phys.clone()));
                    }
                }
                c.expect("$EndElements")?;
            }
            s if s.starts_with('$') && !s.starts_with("$End") => c.skip_to_end(s)?,
            _ => return Err(c.err(n, format!("unexpected line {l:?} outside a section"))),
        }
    }
    let fixed_tag = match fixed {
        FixedGroup::Tag(t) => Some(*t),
        FixedGroup::Name(name) => names.iter().find(|(_, s)| s == name).map(|(t, _)| *t),
    };
    if let Some(tag) = fixed_tag {
        for (nodes, phys) in &elements_line_tags {
            if phys.contains(&tag) {
                raw.fixed_tags.extend_from_slice(nodes);
            }
        }
    }
    assemble(raw, file)
}

/// Maps file node tags to compact indices (file order, nodes of triangles only).
fn assemble(raw: Raw, file: &str) -> Result<TriMesh, MeshError> {
    let invalid = |m: String| MeshError::Invalid {
        file: file.to_string(),
        message: m,
    };
    if raw.triangles.is_empty() {
        return Err(invalid("no triangles (element type 2) in the file".into()));
    }
    let mut by_tag: HashMap<u64, usize> = HashMap::with_capacity(raw.nodes.len());
    for (k, (tag, p, line)) in raw.nodes.iter().enumerate() {
        if p.iter().any(|v| !v.is_finite()) {
            return Err(MeshError::Parse {
                file: file.to_string(),
                line: *line,
                message: format!("node {tag} has a non-finite coordinate"),
            });
        }
        if by_tag.insert(*tag, k).is_some() {
            return Err(MeshError::Parse {
                file: file.to_string(),
                line: *line,
                message: format!("node tag {tag} defined twice"),
            });
        }
    }
    let mut used = vec![false; raw.nodes.len()];
    let mut tri_idx = Vec::with_capacity(raw.triangles.len());
    for (t, line) in &raw.triangles {
        let mut k = [0usize; 3];
        for j in 0..3 {
            k[j] = *by_tag.get(&t[j]).ok_or_else(|| MeshError::Parse {
                file: file.to_string(),
                line: *line,
                message: format!("triangle refers to undefined node {}", t[j]),
            })?;
            used[k[j]] = true;
        }
        tri_idx.push(k);
    }
    let mut new_index = vec![u32::MAX; raw.nodes.len()];
    let mut positions = Vec::new();
    for (k, n) in raw.nodes.iter().enumerate() {
        if used[k] {
            new_index[k] = positions.len() as u32;
            positions.push(n.1);
        }
    }
    let triangles: Vec<[u32; 3]> = tri_idx.iter().map(|t| t.map(|k| new_index[k])).collect();
    let mut fixed: Vec<u32> = raw
        .fixed_tags
        .iter()
        .filter_map(|t| by_tag.get(t))
        .map(|&k| new_index[k])
        .filter(|&i| i != u32::MAX)
        .collect();
    fixed.sort_unstable();
    fixed.dedup();
    let mesh = TriMesh {
        positions,
        triangles,
        fixed,
    };
    mesh.validate().map_err(invalid)?;
    Ok(mesh)
}
