//! Wavefront OBJ reader (vertices and faces; polygons are fan-triangulated).
//!
//! OBJ carries no boundary conditions: the returned mesh has no fixed nodes; set
//! `mesh.fixed` afterwards. Normals, texture coordinates, groups and materials are ignored.

use super::MeshError;
use protocol::geometry::TriMesh;

/// Reads an OBJ file: `v x y z` lines and `f a b c …` faces (1-based or negative relative
/// indices, `a/t/n` forms accepted). Faces with more than three corners are split into a fan.
pub fn read_obj(path: &std::path::Path) -> Result<TriMesh, MeshError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| MeshError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    parse_obj(&text, &file)
}

fn parse_obj(text: &str, file: &str) -> Result<TriMesh, MeshError> {
    let err = |line: usize, message: String| MeshError::Parse {
        file: file.to_string(),
        line,
        message,
    };
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let l = raw.split('#').next().unwrap_or("").trim();
        let mut it = l.split_whitespace();
        match it.next() {
            Some("v") => {
                let v: Vec<f64> = it
                    .map(str::parse::<f64>)
                    .collect::<Result<_, _>>()
                    .map_err(|_| err(n, format!("bad vertex {l:?}: expected v x y z")))?;
                if v.len() < 3 {
                    return Err(err(n, format!("vertex needs 3 coordinates: {l:?}")));
                }
                if v[..3].iter().any(|x| !x.is_finite()) {
                    return Err(err(n, format!("non-finite vertex coordinate: {l:?}")));
                }
                positions.push([v[0], v[1], v[2]]);
            }
            Some("f") => {
                let mut corners = Vec::new();
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let k: i64 = first
                        .parse()
                        .map_err(|_| err(n, format!("bad face index {tok:?}")))?;
                    let count = positions.len() as i64;
                    let idx = if k > 0 { k - 1 } else { count + k };
                    if k == 0 || idx < 0 || idx >= count {
                        return Err(err(
                            n,
                            format!("face index {k} out of range (vertices so far: {count})"),
                        ));
                    }
                    corners.push(idx as u32);
                }
                if corners.len() < 3 {
                    return Err(err(n, format!("face needs at least 3 corners: {l:?}")));
                }
                for k in 1..corners.len() - 1 {
                    triangles.push([corners[0], corners[k], corners[k + 1]]);
                }
            }
            _ => {}
        }
    }
    let mesh = TriMesh {
        positions,
        triangles,
        fixed: Vec::new(),
    };
    mesh.validate().map_err(|m| MeshError::Invalid {
        file: file.to_string(),
        message: m,
    })?;
    Ok(mesh)
}
