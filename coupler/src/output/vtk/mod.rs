//! VTK XML files for ParaView: particles (`.vtp`), membrane (`.vtu`), time series (`.pvd`).
//!
//! Encoding (one choice, everywhere): every `DataArray` is `format="binary"` inline, i.e.
//! base64 of one byte stream = a UInt64 little-endian byte count followed by the raw
//! little-endian values (`header_type="UInt64"`, uncompressed, header and data encoded together
//! as one base64 stream, as VTK's own writer does for uncompressed data). Values are Float64, so
//! what ParaView shows is bit for bit what the solver had; connectivity and offsets are Int64.
//! The file stays valid XML (no raw appended section), about 4/3 of the raw size.

mod polydata;
mod pvd;
mod unstructured;
mod xml;

#[cfg(test)]
mod tests;

pub use polydata::{write_frame_vtp, write_vtp};
pub use pvd::{PvdEntry, PvdSeries};
pub use unstructured::{write_frame_vtu, write_vtu};
