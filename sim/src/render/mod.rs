//! Exposure rendering (stub).
