//! Writers of the run folder: VTK files and PNG plots.
//!
//! - [`vtk`]: particles as `.vtp` (PolyData with one vertex per point), the membrane as `.vtu`
//!   (UnstructuredGrid of triangles), and [`vtk::PvdSeries`], the `.pvd` time series ParaView
//!   opens as one animated data set.
//! - [`plot`]: line plots rendered to PNG by an own rasteriser with an embedded bitmap font, so
//!   a clean machine without system fonts still gets readable figures.
//! - [`csv`]: `history.csv` / `bench.csv` rows, flushed one by one so that a run stopped half
//!   way keeps everything it wrote.
//!
//! Every writer returns `io::Result` and never panics on bad data: a field with the wrong
//! length is an `InvalidInput` error naming the field. Files are written atomically
//! (temporary file in the same folder, then rename), so a reader never sees half a file.

mod atomic;
mod base64;
pub mod csv;
mod number;
pub mod plot;
pub mod vtk;

pub use atomic::write_atomic;
pub use number::format_f64;
