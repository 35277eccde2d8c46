//! Per-roll-out checkpoints: written after every episode, picked up by `--resume` only for
//! the same run (its fingerprint).

use crate::error::StudyError;
use liftcell_core::cell::CellSnapshot;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::Scene;
use serde::Serialize;
use std::path::Path;

/// Where a run keeps its checkpoints, and whether it picks them up.
#[derive(Debug, Clone)]
pub struct Checkpoints {
    /// Folder of `rollout-R.json` files.
    pub dir: std::path::PathBuf,
    /// Continue from the checkpoints found there (else start afresh and overwrite them).
    pub resume: bool,
}

/// A checkpoint file: the run it belongs to and the roll-out's snapshot.
#[derive(Serialize, serde::Deserialize)]
pub(crate) struct CheckpointFile {
    pub(crate) fingerprint: String,
    pub(crate) rollout: usize,
    pub(crate) snapshot: CellSnapshot,
}

/// What identifies a run: the composed scene text, algorithm, seed and episode count. A
/// checkpoint of another run is never picked up.
pub fn run_fingerprint(scene: &Scene, algorithm: Algorithm, seed: u64, episodes: usize) -> String {
    // FNV-1a: stable across builds and platforms.
    let mut h: u64 = 0xcbf29ce484222325;
    let text = format!("{}\n{}\n{}\n{seed}\n{episodes}", scene.composed.text, scene.backend.as_ron(), algorithm.cli_name());
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

pub(crate) fn write_checkpoint(path: &Path, file: &CheckpointFile) -> std::io::Result<()> {
    let text = serde_json::to_string(file).map_err(std::io::Error::other)?;
    // A full disk leaves no half-written temp file behind; the last good checkpoint stays.
    crate::results::replace_whole(path, |f| std::io::Write::write_all(f, text.as_bytes()))
}

pub(crate) fn read_checkpoint(path: &Path, fingerprint: &str, rollout: usize) -> Result<Option<CellSnapshot>, StudyError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(StudyError::Io { path: path.to_owned(), source: e }),
    };
    let file: CheckpointFile = serde_json::from_str(&text).map_err(|e| StudyError::Checkpoint(format!("{}: unreadable checkpoint ({e})", path.display())))?;
    if file.fingerprint != fingerprint || file.rollout != rollout {
        return Err(StudyError::Checkpoint(format!(
            "{}: written by a different run (scene, algorithm, seed or episode count changed); remove it or choose another --out",
            path.display()
        )));
    }
    check_snapshot(&file.snapshot, path, rollout)?;
    Ok(Some(file.snapshot))
}

/// A checkpoint that parses may still not be a roll-out's state: records out of order,
/// duplicated or of another roll-out, a count that disagrees with them, no learners. Such a
/// snapshot would resume into wrong success rates, so it is refused with what is wrong.
pub(crate) fn check_snapshot(snap: &CellSnapshot, path: &Path, rollout: usize) -> Result<(), StudyError> {
    let bad = |why: String| Err(StudyError::Checkpoint(format!("{}: inconsistent checkpoint: {why}; remove it or run without --resume", path.display())));
    if snap.policies.is_empty() {
        return bad("it holds no learner (`policies` is empty)".into());
    }
    if snap.index != snap.records.len() {
        return bad(format!("`index` is {} but it holds {} episode records", snap.index, snap.records.len()));
    }
    for (i, r) in snap.records.iter().enumerate() {
        if r.episode != i || r.rollout != rollout {
            return bad(format!("record {i} is episode {} of roll-out {} (expected episode {i} of roll-out {rollout})", r.episode, r.rollout));
        }
    }
    Ok(())
}
