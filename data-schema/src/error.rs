//! The one error type of file I/O: file, location inside the file, problem.
use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with a file: which file, where inside it (an HDF5 path such as
/// `/particles/radius`, or a config field), and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemaError {
    pub file: PathBuf,
    /// Dataset, attribute or field path inside the file (`/` for the file itself).
    pub location: String,
    pub problem: String,
}

impl SchemaError {
    pub fn new(file: &Path, location: impl Into<String>, problem: impl Into<String>) -> Self {
        Self { file: file.to_path_buf(), location: location.into(), problem: problem.into() }
    }
}

impl fmt::Display for SchemaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.file.display(), self.location, self.problem)
    }
}

impl std::error::Error for SchemaError {}
