//! The participant contract, as the user documentation states it: this module's documentation
//! is `docs/structure-solver.md`, included verbatim, so the crate's docs and the user's docs
//! are one text. `tests/tests/contract_docs.rs` checks that text against the code.
//!
#![doc = include_str!("../../docs/structure-solver.md")]
