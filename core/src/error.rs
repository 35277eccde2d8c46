//! The core's error types.

use std::fmt;
use std::path::PathBuf;

/// One problem in a scene file, located at a line and column (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneIssue {
    /// The file the problem is in.
    pub file: PathBuf,
    /// Line, 1-based.
    pub line: usize,
    /// Column, 1-based.
    pub col: usize,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for SceneIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file.display(), self.line, self.col, self.message)
    }
}

/// Every problem found in a scene, reported together.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct SceneError {
    /// The problems, in file order.
    pub issues: Vec<SceneIssue>,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, issue) in self.issues.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{issue}")?;
        }
        Ok(())
    }
}

/// Errors of the cell runtime and the experiment runner.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    /// The scene is invalid.
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// The backend failed to build or step.
    #[error("backend: {0}")]
    Backend(String),
    /// Writing results failed.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint that cannot be used.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A bisection could not bracket the minimal force.
    #[error("min-force: {0}")]
    MinForce(String),
}
