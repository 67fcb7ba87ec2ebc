//! Membrane meshes: generators of the verification and scene geometries, readers of Gmsh and
//! OBJ files, orientation and volume tools.
//!
//! Every mesh is a [`protocol::geometry::TriMesh`] whose triangles are wound counter-clockwise
//! seen from the gas side, so that the area vector `(x2 − x1) × (x3 − x1)` points into the gas
//! (docs/physics.md, "Contact": ζ). A uniform gas pressure therefore pushes each triangle along `−ζ`.

mod generators;
mod msh;
mod obj;
mod topology;
mod volume;

pub use generators::{disc, rectangle, sphere, tube};
pub use msh::{read_msh, read_msh_with, FixedGroup};
pub use obj::read_obj;
pub use topology::{
    boundary_loops, check_winding, node_elements, orient_consistently, orient_gas_inside,
    NodeElements,
};
pub use volume::{enclosed_volume, CappedVolume};

/// Error of a mesh reader: the file, the line (1-based, 0 when not line-specific) and what is
/// wrong there.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    #[error("cannot read {file}: {message}")]
    Io { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}
