//! Writers of the run folder: VTK files and PNG plots.
