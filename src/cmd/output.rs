//! Writing outputs whole or not at all: every command writes its files
//! through the workspace's one atomic writer (temporary file in the same
//! directory, then rename).

pub use model::io::write_atomic;
