//! The state a roll-out's cell carries from one episode to the next, for checkpoints.

use super::policy::{ForcePolicy, Learner};
use crate::control::{GraspController, Phase};
use crate::episode::{EpisodeLog, EpisodeRecord, EpisodeState, SkippedEpisode};
use crate::schedule::{Clock, Hand, RolloutRng};
use bevy_app::App;
use bevy_ecs::prelude::*;
use rand_chacha::ChaCha8Rng;

/// Everything a roll-out's cell carries from one episode to the next, taken on the idle tick
/// between episodes: restoring it into a fresh cell continues the roll-out exactly as if it
/// had never stopped (each episode builds its physics world anew).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CellSnapshot {
    /// Episodes finished.
    pub index: usize,
    /// Episode generation counter.
    pub generation: u64,
    /// Consecutive vision failures.
    pub vision_failures: u32,
    /// Clock ticks.
    pub tick: u64,
    /// The roll-out's generator.
    pub rng: ChaCha8Rng,
    /// The learners (one per food type).
    pub policies: Vec<ForcePolicy>,
    /// Finished episodes.
    pub records: Vec<EpisodeRecord>,
    /// Skipped draws.
    pub skipped: Vec<SkippedEpisode>,
    /// True when the roll-out is complete.
    pub done: bool,
}

/// The cell's state, if it is at an episode boundary (idle, the next episode due next tick)
/// or finished.
pub fn snapshot(app: &mut App) -> Option<CellSnapshot> {
    let world = app.world_mut();
    let idle = world.query_filtered::<&GraspController, With<Hand>>().iter(world).next().is_some_and(|c| c.phase == Phase::Idle);
    let e = world.resource::<EpisodeState>();
    if !(idle && (e.idle_ready || e.done)) {
        return None;
    }
    let (index, generation, vision_failures, done) = (e.index, e.generation, e.vision_failures, e.done);
    let tick = world.resource::<Clock>().tick;
    let rng = world.resource::<RolloutRng>().0.clone();
    let log = world.resource::<EpisodeLog>();
    let (records, skipped) = (log.records.clone(), log.skipped.clone());
    let policies = world.query::<&Learner>().iter(world).next().map(|l| l.0.clone()).unwrap_or_default();
    Some(CellSnapshot { index, generation, vision_failures, tick, rng, policies, records, skipped, done })
}

/// Puts a snapshot into a freshly built cell (same scene, feed, roll-out and seed).
pub fn restore(app: &mut App, snap: &CellSnapshot) {
    let world = app.world_mut();
    {
        let mut e = world.resource_mut::<EpisodeState>();
        let episodes = e.episodes;
        *e = EpisodeState {
            index: snap.index,
            episodes,
            generation: snap.generation,
            vision_failures: snap.vision_failures,
            idle_ready: true,
            done: snap.done,
            ..Default::default()
        };
    }
    world.resource_mut::<Clock>().tick = snap.tick;
    world.resource_mut::<RolloutRng>().0 = snap.rng.clone();
    {
        let mut log = world.resource_mut::<EpisodeLog>();
        log.records = snap.records.clone();
        log.skipped = snap.skipped.clone();
    }
    for mut l in world.query::<&mut Learner>().iter_mut(world) {
        l.0 = snap.policies.clone();
    }
}

/// [`run_cell`](super::run_cell), calling `checkpoint` with a snapshot after every finished episode (on the
/// idle tick that follows it) and once at the end.
pub fn run_cell_checkpointed(app: &mut App, on_episode: impl FnMut(&EpisodeRecord), mut checkpoint: impl FnMut(CellSnapshot)) -> Vec<EpisodeRecord> {
    run_cell_with(app, on_episode, Some(&mut checkpoint))
}

/// The tick loop of [`run_cell`](super::run_cell) and [`run_cell_checkpointed`]: a snapshot (a
/// copy of every record and policy) is taken only when there is a `checkpoint` to hand it to.
pub(super) fn run_cell_with(
    app: &mut App,
    mut on_episode: impl FnMut(&EpisodeRecord),
    mut checkpoint: Option<&mut dyn FnMut(CellSnapshot)>,
) -> Vec<EpisodeRecord> {
    let mut seen = app.world().resource::<EpisodeLog>().records.len();
    let mut saved = seen;
    loop {
        if app.world().resource::<EpisodeState>().done {
            break;
        }
        app.update();
        let log = app.world().resource::<EpisodeLog>();
        for r in &log.records[seen..] {
            on_episode(r);
        }
        seen = log.records.len();
        if let Some(checkpoint) = checkpoint.as_mut()
            && (seen > saved || app.world().resource::<EpisodeState>().done)
            && let Some(snap) = snapshot(app)
        {
            saved = snap.records.len();
            checkpoint(snap);
        }
    }
    std::mem::take(&mut app.world_mut().resource_mut::<EpisodeLog>().records)
}
