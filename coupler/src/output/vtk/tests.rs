//! Round-trip tests: write small files, parse them back with a minimal XML reader, decode the
//! base64 blocks and compare values bit for bit.

use super::*;
use crate::output::base64;
use protocol::participant::Field;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A parsed XML element (enough of XML for what the writers produce: tags, attributes, text).
#[derive(Debug)]
struct Element {
    name: String,
    attrs: BTreeMap<String, String>,
    text: String,
    children: Vec<Element>,
}

impl Element {
    fn find_all<'a>(&'a self, name: &str, out: &mut Vec<&'a Element>) {
        if self.name == name {
            out.push(self);
        }
        for c in &self.children {
            c.find_all(name, out);
        }
    }
    fn all(&self, name: &str) -> Vec<&Element> {
        let mut v = Vec::new();
        self.find_all(name, &mut v);
        v
    }
    fn child(&self, name: &str) -> &Element {
        self.children
            .iter()
            .find(|c| c.name == name)
            .unwrap_or_else(|| panic!("<{}> has no <{name}>", self.name))
    }
    fn array(&self, name: &str) -> &Element {
        self.children
            .iter()
            .find(|c| c.name == "DataArray" && c.attrs["Name"] == name)
            .unwrap_or_else(|| panic!("no DataArray {name}"))
    }
}

/// Parse a document; panics with a message on any well-formedness error (unbalanced tags,
/// unquoted attributes, text outside the root).
fn parse_xml(text: &str) -> Element {
    let mut s = text.trim_start();
    assert!(s.starts_with("<?xml"), "missing XML declaration");
    s = &s[s.find("?>").unwrap() + 2..];
    let mut stack: Vec<Element> = vec![Element {
        name: String::new(),
        attrs: BTreeMap::new(),
        text: String::new(),
        children: vec![],
    }];
    while !s.is_empty() {
        let lt = s.find('<').unwrap_or(s.len());
        let txt = &s[..lt];
        assert!(!txt.contains('>') && !txt.contains('&'), "bad text {txt:?}");
        stack.last_mut().unwrap().text.push_str(txt.trim());
        s = &s[lt..];
        if s.is_empty() {
            break;
        }
        let gt = s.find('>').expect("unterminated tag");
        let tag = &s[1..gt];
        s = &s[gt + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            let e = stack.pop().unwrap();
            assert_eq!(e.name, name.trim(), "mismatched closing tag");
            stack.last_mut().unwrap().children.push(e);
            continue;
        }
        let self_closing = tag.ends_with('/');
        let tag = tag.trim_end_matches('/');
        let mut parts = tag.splitn(2, char::is_whitespace);
        let name = parts.next().unwrap().to_string();
        let mut rest = parts.next().unwrap_or("").trim();
        let mut attrs = BTreeMap::new();
        while !rest.is_empty() {
            let eq = rest.find("=\"").expect("attribute without =\"");
            let key = rest[..eq].trim().to_string();
            let after = &rest[eq + 2..];
            let end = after.find('"').expect("unterminated attribute");
            let value = &after[..end];
            assert!(!value.contains('<'), "raw < in attribute");
            assert!(
                attrs.insert(key, value.to_string()).is_none(),
                "duplicate attribute"
            );
            rest = after[end + 1..].trim_start();
        }
        let e = Element {
            name,
            attrs,
            text: String::new(),
            children: vec![],
        };
        if self_closing {
            stack.last_mut().unwrap().children.push(e);
        } else {
            stack.push(e);
        }
    }
    assert_eq!(stack.len(), 1, "unclosed tags");
    let mut root = stack.pop().unwrap();
    assert_eq!(root.children.len(), 1, "exactly one root element");
    assert!(root.text.is_empty());
    root.children.pop().unwrap()
}

/// Decode a binary DataArray: base64 → (UInt64 byte count, payload); checks the count.
fn payload(e: &Element) -> Vec<u8> {
    assert_eq!(e.attrs["format"], "binary");
    let bytes = base64::decode(&e.text).expect("valid base64");
    let count = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    assert_eq!(count, bytes.len() - 8, "header byte count");
    bytes[8..].to_vec()
}

fn f64s(e: &Element) -> Vec<u64> {
    assert_eq!(e.attrs["type"], "Float64");
    payload(e)
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn i64s(e: &Element) -> Vec<i64> {
    assert_eq!(e.attrs["type"], "Int64");
    payload(e)
        .chunks_exact(8)
        .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("output-vtk-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn field(name: &str, components: u8, values: Vec<f64>) -> Field {
    Field {
        name: name.into(),
        components,
        values,
    }
}

#[test]
fn vtp_round_trips_points_and_fields_bit_for_bit() {
    let dir = scratch("vtp");
    let positions = vec![
        [0.0, -0.0, 1.0 / 3.0],
        [1e-300, f64::MAX, -2.5],
        [f64::NAN, 7.0, 1e-7],
        [0.1, 0.2, 0.3],
    ];
    let pressure = field("pressure", 1, vec![101325.0, 1.0 / 7.0, -0.0, 5e-324]);
    let velocity = field("velocity", 3, (0..12).map(|i| (i as f64).sin()).collect());
    let fields = vec![
        pressure.clone(),
        velocity.clone(),
        field("a<&\"b", 1, vec![1.0; 4]),
    ];
    let path = dir.join("p.vtp");
    write_vtp(&path, &positions, &fields).unwrap();

    let doc = parse_xml(&std::fs::read_to_string(&path).unwrap());
    assert_eq!(doc.name, "VTKFile");
    assert_eq!(doc.attrs["type"], "PolyData");
    assert_eq!(doc.attrs["header_type"], "UInt64");
    assert_eq!(doc.attrs["byte_order"], "LittleEndian");
    let piece = doc.child("PolyData").child("Piece");
    assert_eq!(piece.attrs["NumberOfPoints"], "4");
    assert_eq!(piece.attrs["NumberOfVerts"], "4");
    let pts = piece.child("Points").array("Points");
    assert_eq!(pts.attrs["NumberOfComponents"], "3");
    let flat: Vec<f64> = positions.iter().flatten().copied().collect();
    assert_eq!(f64s(pts), bits(&flat));
    let pd = piece.child("PointData");
    assert_eq!(f64s(pd.array("pressure")), bits(&pressure.values));
    assert_eq!(pd.array("velocity").attrs["NumberOfComponents"], "3");
    assert_eq!(f64s(pd.array("velocity")), bits(&velocity.values));
    assert!(pd
        .children
        .iter()
        .any(|c| c.attrs["Name"] == "a&lt;&amp;&quot;b"));
    let verts = piece.child("Verts");
    assert_eq!(i64s(verts.array("connectivity")), vec![0, 1, 2, 3]);
    assert_eq!(i64s(verts.array("offsets")), vec![1, 2, 3, 4]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn empty_vtp_is_valid() {
    let dir = scratch("empty");
    let path = dir.join("e.vtp");
    write_vtp(&path, &[], &[field("p", 1, vec![])]).unwrap();
    let doc = parse_xml(&std::fs::read_to_string(&path).unwrap());
    let piece = doc.child("PolyData").child("Piece");
    assert_eq!(piece.attrs["NumberOfPoints"], "0");
    assert!(f64s(piece.child("Points").array("Points")).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn vtu_round_trips_triangles_and_cell_fields() {
    let dir = scratch("vtu");
    let positions = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.5],
    ];
    let triangles = vec![[0, 1, 2], [1, 3, 2]];
    let disp = field("displacement", 3, (0..12).map(|i| i as f64 * 0.1).collect());
    let stress = field("stress_max", 1, vec![1.5e6, -3.25]);
    let path = dir.join("m.vtu");
    write_vtu(
        &path,
        &positions,
        &triangles,
        std::slice::from_ref(&disp),
        std::slice::from_ref(&stress),
    )
    .unwrap();
    let doc = parse_xml(&std::fs::read_to_string(&path).unwrap());
    assert_eq!(doc.attrs["type"], "UnstructuredGrid");
    let piece = doc.child("UnstructuredGrid").child("Piece");
    assert_eq!(piece.attrs["NumberOfPoints"], "4");
    assert_eq!(piece.attrs["NumberOfCells"], "2");
    let cells = piece.child("Cells");
    assert_eq!(i64s(cells.array("connectivity")), vec![0, 1, 2, 1, 3, 2]);
    assert_eq!(i64s(cells.array("offsets")), vec![3, 6]);
    let types = cells.array("types");
    assert_eq!(types.attrs["type"], "UInt8");
    assert_eq!(payload(types), vec![5, 5]);
    assert_eq!(
        f64s(piece.child("PointData").array("displacement")),
        bits(&disp.values)
    );
    assert_eq!(
        f64s(piece.child("CellData").array("stress_max")),
        bits(&stress.values)
    );
    assert_eq!(doc.all("DataArray").len(), 6);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_an_error_naming_the_problem() {
    let dir = scratch("bad");
    let pos = vec![[0.0; 3]; 3];
    let e = write_vtp(
        &dir.join("a.vtp"),
        &pos,
        &[field("density", 1, vec![1.0; 2])],
    )
    .unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::InvalidInput);
    assert!(e.to_string().contains("density"), "{e}");
    let e = write_vtu(&dir.join("b.vtu"), &pos, &[[0, 1, 3]], &[], &[]).unwrap_err();
    assert!(e.to_string().contains("triangle 0"), "{e}");
    let e = write_vtu(
        &dir.join("c.vtu"),
        &pos,
        &[[0, 1, 2]],
        &[],
        &[field("wrinkle_state", 1, vec![])],
    )
    .unwrap_err();
    assert!(e.to_string().contains("wrinkle_state"), "{e}");
    let e = write_vtp(&dir.join("d.vtp"), &pos, &[field("v", 0, vec![])]).unwrap_err();
    assert!(e.to_string().contains("components"), "{e}");
    // Nothing was written for any failed call.
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn pvd_is_valid_after_every_add_and_reloads() {
    let dir = scratch("pvd");
    let path = dir.join("fluid.pvd");
    let mut s = PvdSeries::new(&path);
    for (i, t) in [0.0, 1e-4, 2.5e-4, 1.0 / 3.0].iter().enumerate() {
        s.add(*t, &format!("fluid_{i:06}.vtp")).unwrap();
        let doc = parse_xml(&std::fs::read_to_string(&path).unwrap());
        assert_eq!(doc.attrs["type"], "Collection");
        let sets = doc.child("Collection").all("DataSet");
        assert_eq!(sets.len(), i + 1);
        let back: f64 = sets[i].attrs["timestep"].parse().unwrap();
        assert_eq!(back.to_bits(), t.to_bits());
        assert_eq!(sets[i].attrs["file"], format!("fluid_{i:06}.vtp"));
    }
    s.add_part(0.5, 1, "walls & more.vtp").unwrap();
    let loaded = PvdSeries::load(&path).unwrap();
    assert_eq!(loaded.entries(), s.entries());
    let mut loaded = loaded;
    loaded.truncate_after(1e-4).unwrap();
    assert_eq!(PvdSeries::load(&path).unwrap().entries().len(), 2);
    assert!(s.add(f64::NAN, "x.vtp").is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
