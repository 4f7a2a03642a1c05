//! Granule physics (stub).
