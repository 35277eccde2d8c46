//! Per-roll-out checkpoints: written after every episode, picked up by `--resume` only for
//! the same run (its fingerprint). A roll-out's state (learners, generator, counters) is
//! `rollout-R.json`, replaced whole; its finished episodes are appended to
//! `rollout-R.records.jsonl`, one line each, and the state says how many of those lines it
//! stands on. (Writing every record again into the state after every episode made
//! checkpoints cost about a tenth of a two-core run: README "The fourth round".)

use crate::error::StudyError;
use liftcell_core::cell::CellSnapshot;
use liftcell_core::episode::EpisodeRecord;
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

/// A checkpoint file: the run it belongs to and the roll-out's snapshot, its records in the
/// record log (the first `records_logged` lines) or, as earlier versions wrote it, inline.
#[derive(Serialize, serde::Deserialize)]
pub(crate) struct CheckpointFile {
    pub(crate) fingerprint: String,
    pub(crate) rollout: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) records_logged: Option<usize>,
    pub(crate) snapshot: CellSnapshot,
}

/// The record log beside a roll-out's checkpoint.
pub(crate) fn record_log_path(checkpoint: &Path) -> std::path::PathBuf {
    checkpoint.with_extension("records.jsonl")
}

/// Appends a roll-out's finished episodes to its record log.
pub(crate) struct RecordLog {
    file: std::io::BufWriter<std::fs::File>,
    written: usize,
}

impl RecordLog {
    /// Starts the log of `checkpoint` afresh with `records` (none for a new roll-out, the
    /// resumed ones otherwise: lines a crash left past the last checkpoint are dropped).
    pub(crate) fn start(checkpoint: &Path, records: &[EpisodeRecord]) -> std::io::Result<Self> {
        let path = record_log_path(checkpoint);
        let mut text = String::new();
        for r in records {
            text += &serde_json::to_string(r).map_err(std::io::Error::other)?;
            text.push('\n');
        }
        crate::results::replace_whole(&path, |f| std::io::Write::write_all(f, text.as_bytes()))?;
        let file = std::fs::OpenOptions::new().append(true).open(&path)?;
        Ok(Self { file: std::io::BufWriter::new(file), written: records.len() })
    }

    /// Appends the records past those already written.
    fn append(&mut self, records: &[EpisodeRecord]) -> std::io::Result<()> {
        use std::io::Write;
        for r in records.get(self.written..).unwrap_or_default() {
            serde_json::to_writer(&mut self.file, r).map_err(std::io::Error::other)?;
            self.file.write_all(b"\n")?;
        }
        self.file.flush()?;
        self.written = self.written.max(records.len());
        Ok(())
    }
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

/// Writes a roll-out's checkpoint: the new records appended to its log first, then the state
/// that counts them, so the state never stands on a record the log does not hold.
pub(crate) fn write_checkpoint(path: &Path, log: &mut RecordLog, fingerprint: &str, rollout: usize, mut snapshot: CellSnapshot) -> std::io::Result<()> {
    log.append(&snapshot.records)?;
    let records_logged = Some(std::mem::take(&mut snapshot.records).len());
    let text =
        serde_json::to_string(&CheckpointFile { fingerprint: fingerprint.to_owned(), rollout, records_logged, snapshot }).map_err(std::io::Error::other)?;
    // A full disk leaves no half-written temp file behind; the last good checkpoint stays.
    crate::results::replace_whole(path, |f| std::io::Write::write_all(f, text.as_bytes()))
}

pub(crate) fn read_checkpoint(path: &Path, fingerprint: &str, rollout: usize) -> Result<Option<CellSnapshot>, StudyError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(StudyError::Io { path: path.to_owned(), source: e }),
    };
    let mut file: CheckpointFile =
        serde_json::from_str(&text).map_err(|e| StudyError::Checkpoint(format!("{}: unreadable checkpoint ({e})", path.display())))?;
    if file.fingerprint != fingerprint || file.rollout != rollout {
        return Err(StudyError::Checkpoint(format!(
            "{}: written by a different run (scene, algorithm, seed or episode count changed); remove it or choose another --out",
            path.display()
        )));
    }
    if let Some(n) = file.records_logged {
        file.snapshot.records = read_record_log(path, n)?;
    }
    check_snapshot(&file.snapshot, path, rollout)?;
    Ok(Some(file.snapshot))
}

/// The first `n` records of a checkpoint's log (lines past them are a crash's, after its last
/// checkpoint, and are left out).
fn read_record_log(checkpoint: &Path, n: usize) -> Result<Vec<EpisodeRecord>, StudyError> {
    let path = record_log_path(checkpoint);
    let bad = |why: String| StudyError::Checkpoint(format!("{}: inconsistent checkpoint: {why}; remove it or run without --resume", path.display()));
    // A roll-out's episodes are bounded by the study limit; a log far larger is not one.
    let text = liftcell_core::record::read_bounded(&path, liftcell_core::record::MAX_RECORDING_FILE_BYTES).map_err(|e| bad(e.to_string()))?;
    let mut records = Vec::with_capacity(n.min(1 << 16));
    for (i, line) in text.lines().take(n).enumerate() {
        records.push(serde_json::from_str(line).map_err(|e| bad(format!("line {}: {e}", i + 1)))?);
    }
    if records.len() != n {
        return Err(bad(format!("the checkpoint counts {n} episode records, the log holds {}", records.len())));
    }
    Ok(records)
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
