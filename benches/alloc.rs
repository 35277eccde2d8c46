//! Heap allocations in the hot path, counted (not timed): `cargo bench --bench alloc`.
//!
//! dhat's allocator counts every allocation. It reports allocations and bytes per held
//! physics tick (the scene's 4 steps of 8 solver iterations), per texel read, and per
//! whole LIFT episode through the ECS cell (vision, physics, learner; the thesis scene's first
//! episode, seed 3). The figures are exact counts, not timings, so one run gives them.
//!
//! It also gives the memory of a cell: eight cells of the thesis scene (what a vector env of
//! eight holds) built side by side and each run through its first episode, the heap they hold
//! then per cell, and the peak while they ran.

mod common;

use common::{scene, squeezing_world};
use liftcell_core::cell::{CellBuilder, FoodFeed, run_cell};
use liftcell_core::hand::{PadCalibration, TactileFrame};
use liftcell_core::learn::Algorithm;
use std::sync::Arc;

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

/// Allocations and bytes `f` makes (dhat's heap statistics, before and after).
fn counted(f: impl FnOnce()) -> (u64, u64) {
    let before = dhat::HeapStats::get();
    f();
    let after = dhat::HeapStats::get();
    (after.total_blocks - before.total_blocks, after.total_bytes - before.total_bytes)
}

fn main() {
    // Testing mode: the statistics without a profile file.
    let _profiler = dhat::Profiler::builder().testing().build();
    let (scene, feed) = scene();
    let mut world = squeezing_world(&scene);
    let cal = PadCalibration::default();
    let mut frame = TactileFrame::default();
    let ticks = 300u64;
    let (a, b) = counted(|| {
        for _ in 0..ticks {
            world.step_tick();
        }
    });
    println!("held physics tick: {:.1} allocations, {:.0} bytes per tick ({ticks} ticks)", a as f64 / ticks as f64, b as f64 / ticks as f64);
    let (a, b) = counted(|| {
        for _ in 0..ticks {
            world.read_texels(&cal, &mut frame.pads);
        }
    });
    println!("texel read: {:.1} allocations, {:.0} bytes per tick ({ticks} ticks)", a as f64 / ticks as f64, b as f64 / ticks as f64);
    let installer = liftcell::backends().installer(&scene).expect("backend");
    let s = Arc::new(scene);
    let plan = liftcell_study::rollouts::RolloutPlan { scene: &s, feed: &feed, algorithm: Algorithm::Lift, episodes: 1, seed: 3, backend: &installer };
    // The first run builds what a process builds once (the hand model's cache, rayon's pool).
    plan.rollouts(1, &|_| {});
    let (a, b) = counted(|| {
        plan.rollouts(1, &|_| {});
    });
    println!("one LIFT episode through the ECS cell: {a} allocations, {:.1} MB allocated in all", b as f64 / 1e6);

    let cells = 8;
    let before = dhat::HeapStats::get();
    let mut apps: Vec<_> = (0..cells)
        .map(|i| {
            let policies = liftcell_study::rollouts::fresh_policies(Algorithm::Lift, &feed);
            let mut app = CellBuilder::new(s.clone(), FoodFeed::new(feed.clone(), s.food.order), policies).rollout(i).episodes(1).seed(3).build(&installer);
            run_cell(&mut app, |_| {});
            app
        })
        .collect();
    let after = dhat::HeapStats::get();
    let per_cell = (after.curr_bytes - before.curr_bytes) as f64 / cells as f64;
    println!(
        "memory of a cell after its first episode: {:.2} MB held per cell ({cells} cells side by side); peak heap of the process {:.1} MB",
        per_cell / 1e6,
        after.max_bytes as f64 / 1e6
    );
    apps.clear();
}
