//! Errors of the contact module: one variant per way the input can be wrong.

/// Why a contact search or gas domain could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ContactError {
    #[error("contact mesh has no triangles or no nodes")]
    EmptyMesh,
    #[error("triangle {triangle} refers to node {node}, but the mesh has nodes 0..{n_nodes}")]
    NodeOutOfRange {
        triangle: usize,
        node: u32,
        n_nodes: usize,
    },
    #[error("triangle {triangle} repeats a node: {nodes:?}")]
    RepeatedNode { triangle: usize, nodes: [u32; 3] },
    #[error("edge ({a}, {b}) is shared by {count} triangles; the membrane must be a manifold (at most 2)")]
    NonManifoldEdge { a: u32, b: u32, count: usize },
    #[error(
        "triangles {first} and {second} traverse edge ({a}, {b}) in the same direction: \
         inconsistent winding (all triangles must be counter-clockwise seen from the gas side)"
    )]
    InconsistentWinding {
        a: u32,
        b: u32,
        first: usize,
        second: usize,
    },
    #[error("contact parameter `{name}` = {value} is out of range: allowed {allowed}")]
    Parameter {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    #[error("node positions: expected {expected} nodes, got {got}")]
    NodeCount { expected: usize, got: usize },
    #[error("reported particles: {particles} positions but {ids} ids (one id per particle)")]
    IdCount { particles: usize, ids: usize },
    #[error("{what} {index} has a non-finite position {position:?}")]
    NonFinite {
        what: &'static str,
        index: u64,
        position: [f64; 3],
    },
    #[error("cap ring: {0}")]
    CapRing(String),
}
