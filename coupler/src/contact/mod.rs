//! Contact search and penalty coupling (SPEC §4).
