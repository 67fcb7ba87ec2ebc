//! The membrane as a VTK XML UnstructuredGrid (`.vtu`) of linear triangles (VTK_TRIANGLE = 5),
//! with nodal fields (displacement, velocity) and element fields (stress, wrinkle state).

use super::xml;
use crate::output::write_atomic;
use protocol::participant::{Field, OutputFrame};
use std::io;
use std::path::Path;

/// VTK cell type id of a linear triangle.
const VTK_TRIANGLE: u8 = 5;

/// Write a triangle mesh with point and cell fields as a `.vtu` file (atomically).
///
/// Every triangle index must be a valid node index, every point field must hold
/// `positions.len() × components` values and every cell field `triangles.len() × components`;
/// otherwise an `InvalidInput` error names the offending triangle or field.
pub fn write_vtu(
    path: &Path,
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    point_fields: &[Field],
    cell_fields: &[Field],
) -> io::Result<()> {
    let n = positions.len();
    let m = triangles.len();
    if let Some((e, t)) = triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
    {
        return Err(xml::invalid(format!(
            "triangle {e} = {t:?} refers to a node ≥ {n}, the number of nodes"
        )));
    }
    xml::check_fields(point_fields, n, "point")?;
    xml::check_fields(cell_fields, m, "cell")?;
    let mut out = Vec::with_capacity(32 * n + 64 * m + 1024);
    xml::file_header(&mut out, "UnstructuredGrid");
    out.extend_from_slice(b"  <UnstructuredGrid>\n");
    out.extend_from_slice(
        format!("    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{m}\">\n").as_bytes(),
    );
    xml::field_section(&mut out, "PointData", point_fields);
    xml::field_section(&mut out, "CellData", cell_fields);
    out.extend_from_slice(b"      <Points>\n");
    xml::points_array(&mut out, "        ", positions);
    out.extend_from_slice(b"      </Points>\n      <Cells>\n");
    let connectivity = xml::i64_bytes(triangles.iter().flatten().map(|&i| i64::from(i)));
    let offsets = xml::i64_bytes((1..=m as i64).map(|c| 3 * c));
    let types = vec![VTK_TRIANGLE; m];
    xml::data_array(
        &mut out,
        "        ",
        "Int64",
        "connectivity",
        1,
        &connectivity,
    );
    xml::data_array(&mut out, "        ", "Int64", "offsets", 1, &offsets);
    xml::data_array(&mut out, "        ", "UInt8", "types", 1, &types);
    out.extend_from_slice(b"      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    write_atomic(path, |w| w.write_all(&out))
}

/// Write the nodes of an output frame (membrane) on the given triangles.
pub fn write_frame_vtu(path: &Path, frame: &OutputFrame, triangles: &[[u32; 3]]) -> io::Result<()> {
    write_vtu(
        path,
        &frame.positions,
        triangles,
        &frame.point_fields,
        &frame.cell_fields,
    )
}
