//! Pieces of VTK XML shared by the PolyData and UnstructuredGrid writers.

use crate::output::base64;
use protocol::participant::Field;
use std::io;

/// `<?xml …?>` and the opening `<VTKFile>` tag of a data set of `kind` ("PolyData", …).
pub fn file_header(out: &mut Vec<u8>, kind: &str) {
    out.extend_from_slice(b"<?xml version=\"1.0\"?>\n");
    out.extend_from_slice(
        format!(
            "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" \
             header_type=\"UInt64\">\n"
        )
        .as_bytes(),
    );
}

/// Escape the five XML special characters of an attribute value.
pub fn escape_attr(s: &str) -> String {
    let mut e = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => e.push_str("&amp;"),
            '<' => e.push_str("&lt;"),
            '>' => e.push_str("&gt;"),
            '"' => e.push_str("&quot;"),
            '\'' => e.push_str("&apos;"),
            c => e.push(c),
        }
    }
    e
}

/// One `<DataArray format="binary">` of `components` × n values whose little-endian bytes are
/// `data`: base64 of (UInt64 byte count ‖ data).
pub fn data_array(
    out: &mut Vec<u8>,
    indent: &str,
    ty: &str,
    name: &str,
    components: usize,
    data: &[u8],
) {
    out.extend_from_slice(
        format!(
            "{indent}<DataArray type=\"{ty}\" Name=\"{}\" NumberOfComponents=\"{components}\" \
             format=\"binary\">\n{indent}  ",
            escape_attr(name)
        )
        .as_bytes(),
    );
    let mut block = Vec::with_capacity(8 + data.len());
    block.extend_from_slice(&(data.len() as u64).to_le_bytes());
    block.extend_from_slice(data);
    base64::encode_into(&block, out);
    out.extend_from_slice(format!("\n{indent}</DataArray>\n").as_bytes());
}

pub fn f64_bytes(values: impl Iterator<Item = f64>) -> Vec<u8> {
    values.flat_map(f64::to_le_bytes).collect()
}

pub fn i64_bytes(values: impl Iterator<Item = i64>) -> Vec<u8> {
    values.flat_map(i64::to_le_bytes).collect()
}

pub fn points_array(out: &mut Vec<u8>, indent: &str, positions: &[[f64; 3]]) {
    let bytes = f64_bytes(positions.iter().flatten().copied());
    data_array(out, indent, "Float64", "Points", 3, &bytes);
}

/// Check that every field carries `count` tuples; the error names the field.
pub fn check_fields(fields: &[Field], count: usize, what: &str) -> io::Result<()> {
    for f in fields {
        if f.name.is_empty() {
            return Err(invalid(format!("a {what} field has an empty name")));
        }
        if f.components == 0 {
            return Err(invalid(format!(
                "{what} field `{}`: components is 0, allowed 1 to 255",
                f.name
            )));
        }
        let expected = count * usize::from(f.components);
        if f.values.len() != expected {
            return Err(invalid(format!(
                "{what} field `{}` has {} values, expected {} ({} {what}s × {} components)",
                f.name,
                f.values.len(),
                expected,
                count,
                f.components
            )));
        }
    }
    Ok(())
}

/// `<PointData>` / `<CellData>` with one Float64 array per field.
pub fn field_section(out: &mut Vec<u8>, tag: &str, fields: &[Field]) {
    if fields.is_empty() {
        out.extend_from_slice(format!("      <{tag}/>\n").as_bytes());
        return;
    }
    out.extend_from_slice(format!("      <{tag}>\n").as_bytes());
    for f in fields {
        let bytes = f64_bytes(f.values.iter().copied());
        data_array(
            out,
            "        ",
            "Float64",
            &f.name,
            usize::from(f.components),
            &bytes,
        );
    }
    out.extend_from_slice(format!("      </{tag}>\n").as_bytes());
}

pub fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}
