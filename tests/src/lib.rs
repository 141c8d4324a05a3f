//! End-to-end tests on reduced grids live in `tests/tests/`.
