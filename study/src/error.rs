//! The study crate's error: what can stop a study, a merge, a replay or a results file, by
//! kind, so that a front end decides what to do (the CLI's exit status, Python's exception)
//! without reading the message.

use crate::study::Refusal;
use liftcell_core::backend::BackendError;
use liftcell_core::error::SceneError;
use std::path::PathBuf;

/// Why a study, a merge, a replay or the writing of its files failed.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The scene is invalid (every problem, located at `file:line:col`).
    #[error("{0}")]
    Scene(#[from] SceneError),
    /// The scene's backend could not be built.
    #[error("{0}")]
    Backend(#[from] BackendError),
    /// A request outside the study's bounds (the CLI says it with its flag, Python with the
    /// keyword).
    #[error("{0}")]
    Refused(#[from] Refusal),
    /// A scene that asks for ROS 2 where it cannot be had (not built in, no camera, no domain).
    #[error("{0}")]
    Ros2(String),
    /// The DDS stack refused the scene's camera or live topics.
    #[error("{0}")]
    Dds(#[from] liftcell_ros2::Ros2Error),
    /// Reading or writing a file failed.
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
    /// A bisection could not bracket the minimal force, or a sweep's episode gave no row.
    #[error("min-force: {0}")]
    MinForce(String),
    /// Shards that do not make one whole study.
    #[error("{0}")]
    Shards(String),
    /// A recording that cannot be replayed.
    #[error("{0}")]
    Recording(String),
    /// A recording's file that cannot be read (absent, too large, not a regular file, a bad
    /// line).
    #[error("{0}")]
    Read(#[from] liftcell_core::record::RecordingError),
    /// The scene's arm cannot make the trip (out of reach, in the way of an obstacle).
    #[error("arm: {0}")]
    Trip(#[from] liftcell_core::arm::path::PathError),
    /// The scene's arm cannot be read.
    #[error("arm.urdf: {0}")]
    Arm(#[from] liftcell_core::kinematics::KinematicsError),
}
