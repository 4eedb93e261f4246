//! # featherlift-tests
//!
//! System tests of the whole product; see `tests/tests/`.
