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

/// Value problems found by a check, each at the path of the field it is about
/// (`learner.alpha`, `backend.physics_hz`, `food.types[0].mass`): the one shape every value
/// check of a scene, a food type and a backend's settings collects into. The scene turns each
/// into a [`SceneIssue`] at its field's `file:line:col`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Issues(Vec<(String, String)>);

impl Issues {
    /// No problems yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Field `field` is wrong: `message` says how and what was expected.
    pub fn push(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.0.push((field.into(), message.into()));
    }

    /// `v` against its bound (one of [`crate::limits`]'s ranges).
    pub fn bound(&mut self, field: &str, v: f64, range: crate::limits::Range) {
        if let Some(m) = range.check(v) {
            self.push(field, m);
        }
    }

    /// A count against its bound.
    pub fn count(&mut self, field: &str, v: u64, range: crate::limits::Range) {
        if let Some(m) = range.check_count(v) {
            self.push(field, m);
        }
    }

    /// No problem was found.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// How many problems.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// The problems, as `(field, message)`.
    pub fn iter(&self) -> std::slice::Iter<'_, (String, String)> {
        self.0.iter()
    }
}

impl Extend<(String, String)> for Issues {
    fn extend<I: IntoIterator<Item = (String, String)>>(&mut self, iter: I) {
        self.0.extend(iter);
    }
}

impl IntoIterator for Issues {
    type Item = (String, String);
    type IntoIter = std::vec::IntoIter<(String, String)>;

    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}

impl<'a> IntoIterator for &'a Issues {
    type Item = &'a (String, String);
    type IntoIter = std::slice::Iter<'a, (String, String)>;

    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}
