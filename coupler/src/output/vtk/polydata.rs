//! Particles as VTK XML PolyData (`.vtp`): every point is one vertex cell (`Verts`), so
//! ParaView renders them directly (Points / Point Gaussian representation) and filters that
//! need cells (Glyph, Threshold) work without a preceding "Generate vertices" step.

use super::xml;
use crate::output::write_atomic;
use protocol::participant::{Field, OutputFrame};
use std::io;
use std::path::Path;

/// Write `positions` with their `point_fields` as a `.vtp` file (atomically).
///
/// Each field must hold `positions.len() × components` values, otherwise the error names it.
pub fn write_vtp(path: &Path, positions: &[[f64; 3]], point_fields: &[Field]) -> io::Result<()> {
    let n = positions.len();
    xml::check_fields(point_fields, n, "point")?;
    let mut out = Vec::with_capacity(64 * n + 1024);
    xml::file_header(&mut out, "PolyData");
    out.extend_from_slice(b"  <PolyData>\n");
    out.extend_from_slice(
        format!(
            "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" \
             NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
        )
        .as_bytes(),
    );
    xml::field_section(&mut out, "PointData", point_fields);
    out.extend_from_slice(b"      <Points>\n");
    xml::points_array(&mut out, "        ", positions);
    out.extend_from_slice(b"      </Points>\n      <Verts>\n");
    // Vertex i is the single point i; offsets are the end of each cell's connectivity.
    let connectivity = xml::i64_bytes(0..n as i64);
    let offsets = xml::i64_bytes(1..=n as i64);
    xml::data_array(
        &mut out,
        "        ",
        "Int64",
        "connectivity",
        1,
        &connectivity,
    );
    xml::data_array(&mut out, "        ", "Int64", "offsets", 1, &offsets);
    out.extend_from_slice(b"      </Verts>\n    </Piece>\n  </PolyData>\n</VTKFile>\n");
    write_atomic(path, |w| w.write_all(&out))
}

/// Write the points of an output frame (fluid particles) with its point fields.
pub fn write_frame_vtp(path: &Path, frame: &OutputFrame) -> io::Result<()> {
    write_vtp(path, &frame.positions, &frame.point_fields)
}
