//! A run's result files: `episodes.csv`, `skipped.csv`, `summary.json`, the learners, the
//! success plots, a study's figures and `report.md`, each written all or nothing.

use crate::claims::ClaimRow;
use crate::error::StudyError;
use crate::plots;
use crate::rollouts::{RunResult, Summary, across_rollouts, metric_curve, moving_average, sequences, success_curves, success_of, summarise};
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::{FeedType, Scene};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Writes a run's files into `out`: episodes.csv, skipped.csv, learners/, success.svg/.png (and
/// success_by_type.svg/.png for a mixed feed), summary.json; returns the summary.
pub fn write_run_outputs(out: &Path, s: &Scene, feed: &[FeedType], result: &RunResult, wall: f64) -> Result<Summary, StudyError> {
    let (names, features_of) = feature_columns(feed);
    // All or nothing: a write that fails (a full disk) leaves the folder's earlier files.
    write_staged(out, |dir| {
        write_episodes_csv(&dir.join("episodes.csv"), result, &names, &features_of)?;
        write_skipped_csv(&dir.join("skipped.csv"), result)?;
        write_learners(&dir.join("learners"), result)?;
        write_success_plot(&dir.join("success"), result, s.experiment.success_window)?;
        if feed.len() > 1 {
            write_success_by_type_plot(&dir.join("success_by_type"), result, s.experiment.success_window)?;
        }
        let mut summary = summarise(result, s.experiment.success_window, wall);
        summary.reference = s.experiment.reference.clone();
        write_json_atomic(&dir.join("summary.json"), &summary)?;
        Ok(summary)
    })
}

/// The feature columns of `episodes.csv` (the union over the feed's types, in order) and
/// each type's own features.
pub fn feature_columns(feed: &[FeedType]) -> (Vec<String>, Vec<Vec<String>>) {
    let features_of: Vec<Vec<String>> = feed.iter().map(|t| t.learner.ranges.features.iter().map(|f| f.name.clone()).collect()).collect();
    let mut names: Vec<String> = Vec::new();
    for n in features_of.iter().flatten() {
        if !names.contains(n) {
            names.push(n.clone());
        }
    }
    (names, features_of)
}

/// Writes `episodes.csv` (one row per roll-out × episode; fixed number formatting, so the
/// same scene and seed give the same bytes).
/// `feature_names` are the columns (the union over the feed's types); each row fills the
/// features its type's learner uses (`features_of[food_index]`) and leaves the rest empty.
pub fn write_episodes_csv(path: &Path, result: &RunResult, feature_names: &[String], features_of: &[Vec<String>]) -> Result<(), StudyError> {
    let io = |e: std::io::Error| StudyError::Io { path: path.to_owned(), source: e };
    let mut w = csv::Writer::from_path(path).map_err(|e| io(e.into()))?;
    let arm = result.records.iter().any(|r| r.trip.is_some());
    w.write_record(episode_header(feature_names, arm)).map_err(|e| io(e.into()))?;
    for r in &result.records {
        w.write_record(episode_row(result.algorithm, r, feature_names, features_of, arm)).map_err(|e| io(e.into()))?;
    }
    w.flush().map_err(io)
}

/// The columns of `episodes.csv` for these feature columns.
pub fn episode_header(feature_names: &[String], arm: bool) -> Vec<String> {
    let mut header: Vec<String> = ["algorithm", "rollout", "episode", "food", "scale"].map(String::from).to_vec();
    header.extend(feature_names.iter().map(|n| format!("{n}_mm")));
    header.extend(
        [
            "initial_action",
            "initial_force_n",
            "success",
            "reason",
            "r0",
            "J",
            "J_force",
            "J_disturbance",
            "mean_force_n",
            "peak_force_n",
            "min_force_n",
            "force_over_minimum",
            "peak_pressure_kpa",
            "damaged",
            "plastic_volume_mm3",
            "bruised",
        ]
        .map(String::from),
    );
    // A scene with `arm:`: what the trip asked of the grasp (docs/arm.md).
    if arm {
        header.extend(["peak_tool_acceleration_m_s2", "trip_load_factor", "transport_force_over_minimum", "delivered"].map(String::from));
    }
    header
}

/// One episode's row of `episodes.csv` (the fields of [`episode_header`]).
pub fn episode_row(algorithm: Algorithm, r: &EpisodeRecord, feature_names: &[String], features_of: &[Vec<String>], arm: bool) -> Vec<String> {
    let mut row = vec![algorithm.cli_name().to_owned(), r.rollout.to_string(), r.episode.to_string(), r.food.clone(), format!("{:.6}", r.scale)];
    let own = features_of.get(r.food_index).map(Vec::as_slice).unwrap_or_default();
    row.extend(
        feature_names.iter().map(|name| own.iter().position(|n| n == name).and_then(|i| r.features.get(i)).map(|f| format!("{f:.3}")).unwrap_or_default()),
    );
    let l = &r.learning;
    row.extend([
        r.initial_action.to_string(),
        format!("{:.4}", r.initial_force_n),
        u8::from(r.success).to_string(),
        r.reason.as_str().to_owned(),
        format!("{:.6}", l.r0),
        format!("{:.6}", l.j),
        format!("{:.6}", l.j_force),
        format!("{:.6}", l.j_disturbance),
        format!("{:.4}", r.mean_force_n),
        format!("{:.4}", r.peak_force_n),
        r.min_force_n.map(|m| format!("{m:.4}")).unwrap_or_default(),
        r.min_force_n.filter(|_| r.held()).map(|m| format!("{:.4}", r.mean_force_n / m)).unwrap_or_default(),
        format!("{:.2}", r.peak_pressure_kpa),
        u8::from(r.damaged).to_string(),
        r.plastic_volume_mm3.map(|v| format!("{v:.1}")).unwrap_or_default(),
        u8::from(r.bruised).to_string(),
    ]);
    if arm {
        let t = r.trip.as_ref();
        row.extend([
            t.map(|t| format!("{:.4}", t.peak_acceleration_m_s2)).unwrap_or_default(),
            t.map(|t| format!("{:.4}", t.load_factor)).unwrap_or_default(),
            t.and_then(|t| t.transport_force_over_minimum).map(|v| format!("{v:.4}")).unwrap_or_default(),
            u8::from(t.is_some_and(|t| t.delivered)).to_string(),
        ]);
    }
    row
}

/// One CSV line of `fields` (quoted as the csv crate quotes them in `episodes.csv`).
pub fn csv_line(fields: &[String]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let _ = w.write_record(fields);
    let bytes = w.into_inner().unwrap_or_default();
    String::from_utf8_lossy(&bytes).trim_end_matches(['\r', '\n']).to_owned()
}

/// Writes `skipped.csv`: the draws the vision pipeline could not measure, and why.
pub fn write_skipped_csv(path: &Path, result: &RunResult) -> Result<(), StudyError> {
    let io = |e: std::io::Error| StudyError::Io { path: path.to_owned(), source: e };
    let mut w = csv::Writer::from_path(path).map_err(|e| io(e.into()))?;
    w.write_record(["rollout", "episode", "reason"]).map_err(|e| io(e.into()))?;
    for k in &result.skipped {
        w.write_record([k.rollout.to_string(), k.episode.to_string(), k.reason.clone()]).map_err(|e| io(e.into()))?;
    }
    w.flush().map_err(io)
}

/// Writes `STEM.svg` and `STEM.png`: the moving-average success over episodes, mean ± std
/// over roll-outs.
pub fn write_success_plot(stem: &Path, result: &RunResult, window: usize) -> Result<(), StudyError> {
    let points = across_rollouts(&success_curves(result, window));
    let title = format!("{}: {window}-episode success, {} roll-outs", result.algorithm.cli_name(), result.rollouts);
    let series = [plots::Series { label: "mean ± std over roll-outs".into(), points }];
    plots::write_chart(stem, &plots::Chart { title: &title, x_label: "episode", y_label: "success rate", y_range: Some((0.0, 1.02)), x_decimals: 0 }, &series)
}

/// Writes `STEM.svg` and `STEM.png` for a mixed feed: each food type's moving-average success
/// over its own sequence of objects (the `k`-th lettuce of each roll-out, …), mean ± std over
/// roll-outs, one colour per type.
pub fn write_success_by_type_plot(stem: &Path, result: &RunResult, window: usize) -> Result<(), StudyError> {
    let series: Vec<plots::Series> = result
        .food_types
        .iter()
        .map(|food| {
            let seqs = sequences(result, Some(food));
            let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
            let w = window.min(len).max(1);
            let per: Vec<Vec<f64>> = seqs.iter().map(|s| moving_average(&s.iter().map(|x| success_of(x)).collect::<Vec<_>>(), w)).collect();
            plots::Series { label: food.clone(), points: across_rollouts(&per) }
        })
        .collect();
    let title = format!("{}: success per food type ({window}-object window), {} roll-outs", result.algorithm.cli_name(), result.rollouts);
    plots::write_chart(
        stem,
        &plots::Chart { title: &title, x_label: "objects of the type", y_label: "success rate", y_range: Some((0.0, 1.02)), x_decimals: 0 },
        &series,
    )
}

/// The thesis's figures 8-1 to 8-4 and the success curve for a study: `r0`, `J`, `J_force`,
/// `J_disturbance` (learners only) and the moving-average success and applied/minimal force
/// (every algorithm), mean ± std over roll-outs, all algorithms on shared axes; SVG and PNG.
/// Returns the figure file stems written.
pub fn write_experiment_figures(dir: &Path, results: &[RunResult], window: usize) -> Result<Vec<String>, StudyError> {
    type Metric = fn(&EpisodeRecord) -> f64;
    /// File stem, title, y label, y range, smoothed, the metric.
    type Figure<'a> = (&'a str, &'a str, &'a str, Option<(f64, f64)>, bool, Metric);
    let figures: [Figure<'_>; 6] = [
        ("success", "success rate (moving average)", "success", Some((0.0, 1.02)), false, |r| f64::from(u8::from(r.success))),
        ("r0", "outer reward r0 (fig. 8-1)", "r0", None, true, |r| r.learning.r0),
        ("J", "return J (fig. 8-2)", "J", None, true, |r| r.learning.j),
        ("J_force", "force part of the return J_force (fig. 8-3)", "J_force", None, true, |r| r.learning.j_force),
        ("J_disturbance", "disturbance part of the return J_disturbance (fig. 8-4)", "J_disturbance", None, true, |r| r.learning.j_disturbance),
        ("force_over_minimum", "applied / minimal holding force (successful episodes)", "ratio", None, false, |r| {
            r.min_force_n.filter(|_| r.held()).map_or(f64::NAN, |m| r.mean_force_n / m)
        }),
    ];
    let mut written = Vec::new();
    for (name, title, y_label, range, learners_only, metric) in figures {
        let series: Vec<plots::Series> = results
            .iter()
            .filter(|r| !learners_only || r.algorithm.learns())
            .map(|r| plots::Series { label: r.algorithm.cli_name().to_owned(), points: metric_curve(r, window, metric) })
            .collect();
        let title = format!("{title}, {window}-episode window");
        plots::write_chart(
            &dir.join(format!("fig_{name}")),
            &plots::Chart { title: &title, x_label: "episode", y_label, y_range: range, x_decimals: 0 },
            &series,
        )?;
        written.push(format!("fig_{name}"));
    }
    Ok(written)
}

/// The thesis's simulation numbers (docs/design.md §8): first 30 episodes and best moving average, %.
pub fn thesis_numbers(algorithm: Algorithm) -> Option<(&'static str, &'static str)> {
    match algorithm {
        Algorithm::Lift => Some(("67.7 ± 8.6 %", "96.3 ± 2.3 % (240–246)")),
        Algorithm::FlatQLambda => Some(("43.3 ± 8.6 %", "52.3 ± 18.1 % (after 265)")),
        Algorithm::LiftNoAssumptions => Some(("35.3 ± 11.8 %", "89.3 ± 5.3 % (after 273)")),
        Algorithm::LiftCmaEs | Algorithm::Romano => None,
    }
}

/// Writes `report.md` for a study: the headline table next to the thesis's (every seed's
/// roll-outs pooled), the claims table (`claims`, [`crate::claims`]) with how it was
/// computed, and the figures.
pub fn write_report(path: &Path, scene: &Scene, seeds: &[u64], summaries: &[Summary], claims: &[ClaimRow], figures: &[String]) -> Result<String, StudyError> {
    let mut md = String::new();
    md.push_str(&format!("# Study: {}\n\n", scene.name));
    if let Some(s) = summaries.first() {
        let per_seed = s.rollouts / seeds.len().max(1);
        let seeds_text = match seeds {
            [one] => format!("seed {one}"),
            _ => format!("{} seeds ({}) × {per_seed} roll-outs, pooled", seeds.len(), seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")),
        };
        md.push_str(&format!(
            "{} roll-outs × {} episodes, {seeds_text}, {}-episode windows; mean ± std over roll-outs.\n\n",
            s.rollouts, s.episodes, s.figures.success_window
        ));
    }
    md.push_str("| algorithm | first window | best window (ends at) | last window | applied/minimal force, first → last window | within 1.25× of the minimum (all / last window) | damage (last window) | bruised (last window) | wall, this invocation | thesis: first 30 | thesis: best |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for s in summaries {
        let a = Algorithm::from_cli_name(&s.algorithm);
        let (tf, tb) = a.and_then(thesis_numbers).unwrap_or(("–", "–"));
        md.push_str(&format!(
            "| {} | {:.3} ± {:.3} | {:.3} ± {:.3} ({}) | {:.3} ± {:.3} | {:.2} → {:.2} ± {:.2} | {:.0} % / {:.0} % | {:.3} | {:.3} | {:.0} s | {tf} | {tb} |\n",
            s.algorithm,
            s.figures.success_first_window.mean,
            s.figures.success_first_window.std,
            s.figures.success_best_window.mean,
            s.figures.success_best_window.std,
            s.figures.success_best_window.episode,
            s.figures.success_last_window.mean,
            s.figures.success_last_window.std,
            s.figures.force_over_minimum_first_window.mean,
            s.figures.force_over_minimum.mean,
            s.figures.force_over_minimum.std,
            100.0 * s.figures.force_efficiency.within_1_25,
            100.0 * s.figures.force_efficiency.last_window_within_1_25,
            s.figures.damage_rate_last_window,
            s.figures.bruise_rate_last_window,
            s.wall_s,
        ));
    }
    let get = |name: &str| summaries.iter().find(|s| s.algorithm == name);
    if let Some(r) = &scene.experiment.reference {
        md.push_str(&format!("\nReference for this scene: {r}\n"));
    }
    md.push_str("\nThe thesis columns are its simulation experiment (docs/design.md §8).\n\n");
    md.push_str(&claims_table(claims));
    if let (Some(l), Some(r)) = (get("lift"), get("romano")) {
        md.push_str(&format!(
            "\nAgainst the hand-tuned Romano controller: success in the last window {:.3} (LIFT) vs {:.3}, applied/minimal force {:.2} vs {:.2}.\n",
            l.figures.success_last_window.mean, r.figures.success_last_window.mean, l.figures.force_over_minimum.mean, r.figures.force_over_minimum.mean
        ));
    }
    md.push_str("\n## Figures\n\n");
    for f in figures {
        md.push_str(&format!("![{f}]({f}.png)\n\n"));
    }
    md.push_str("Per algorithm, `ALGORITHM/` (`ALGORITHM/seed-S/` for each seed of a multi-seed study) holds `episodes.csv`, `summary.json`, `skipped.csv`, the learners and `success.svg`/`.png`; `claims.json` holds the claims table.\n");
    write_text_atomic(path, &md)?;
    Ok(md)
}

/// The report's claims section: one row per claim the study's algorithms can measure, then
/// how the intervals and verdicts were computed.
pub fn claims_table(claims: &[ClaimRow]) -> String {
    let mut md = String::from("## The thesis's claims\n\n");
    if claims.is_empty() {
        md.push_str("This study's algorithms measure none of the thesis's claims (they need LIFT, flat Q(λ) or LIFT without assumptions).\n\n");
    } else {
        md.push_str("| claim | thesis | statistic | ours (95 % interval) | bound | roll-outs | verdict |\n|---|---|---|---|---|---|---|\n");
        for c in claims {
            let v = |x: f64| format!("{:.1}", x * c.scale);
            md.push_str(&format!(
                "| {} ({}) | {} | {} | {}{} [{}, {}] | {} | {} | **{}** |\n",
                c.claim,
                c.source,
                c.thesis,
                c.statistic,
                v(c.ours.value),
                c.unit,
                v(c.ours.lo),
                v(c.ours.hi),
                c.test.describe(c.scale, c.unit),
                c.rollouts.iter().map(usize::to_string).collect::<Vec<_>>().join(" vs "),
                c.verdict.word()
            ));
        }
        md.push('\n');
    }
    md.push_str(&crate::claims::method(crate::claims::RESAMPLES));
    md.push('\n');
    md
}

/// Writes each roll-out's final learners to `DIR/rollout-R.json` (`{"rollout", "algorithm",
/// "types": [{"food", "learner"}]}`; tables sparse), atomically: what a study keeps even when
/// a fault stopped it.
pub fn write_learners(dir: &Path, result: &RunResult) -> Result<(), StudyError> {
    std::fs::create_dir_all(dir).map_err(|e| StudyError::Io { path: dir.to_owned(), source: e })?;
    for (i, learners) in result.learners.iter().enumerate() {
        let r = result.first_rollout + i;
        let types: Vec<serde_json::Value> =
            learners.iter().zip(&result.food_types).map(|(l, food)| serde_json::json!({ "food": food, "learner": l })).collect();
        let doc = serde_json::json!({ "rollout": r, "algorithm": result.algorithm.cli_name(), "types": types });
        let text = serde_json::to_string(&doc).map_err(|e| StudyError::Io { path: dir.to_owned(), source: std::io::Error::other(e) })?;
        let path = dir.join(format!("rollout-{r}.json"));
        write_atomic(&path, |f| std::io::Write::write_all(f, text.as_bytes())).map_err(|e| StudyError::Io { path: path.clone(), source: e })?;
    }
    Ok(())
}

/// Writes text atomically (temp file + rename): a crash never leaves half a page.
pub fn write_text_atomic(path: &Path, text: &str) -> Result<(), StudyError> {
    write_atomic(path, |f| std::io::Write::write_all(f, text.as_bytes())).map_err(|e| StudyError::Io { path: path.to_owned(), source: e })
}

/// Writes any serialisable value as pretty JSON, atomically (temp file + rename), so a crash
/// never leaves half a results file.
pub fn write_json_atomic(path: &Path, value: &impl Serialize) -> Result<(), StudyError> {
    let io = |e: std::io::Error| StudyError::Io { path: path.to_owned(), source: e };
    let text = serde_json::to_string_pretty(value).map_err(|e| io(std::io::Error::other(e)))?;
    // A full disk leaves no half-written temp file behind.
    write_atomic(path, |f| std::io::Write::write_all(f, (text + "\n").as_bytes())).map_err(io)
}

/// Refuses an output path that would destroy something: one that exists and is not a
/// regular file (a directory, a device, a FIFO, a symbolic link — replaced, they would be
/// gone), or one inside a folder the same command reads (`inputs`: a recording). `flag`
/// names the option in the message.
pub fn check_output(flag: &str, out: &Path, inputs: &[&Path]) -> Result<(), String> {
    if let Ok(m) = std::fs::symlink_metadata(out)
        && !m.file_type().is_file()
    {
        let what = if m.file_type().is_symlink() {
            "a symbolic link"
        } else if m.is_dir() {
            "a directory"
        } else {
            "not a regular file (a device, a FIFO or a socket)"
        };
        return Err(format!("{flag} {}: is {what}; write to a regular file or a new path", out.display()));
    }
    let absolute = |p: &Path| -> PathBuf {
        let p = if p.is_absolute() { p.to_owned() } else { std::env::current_dir().map(|d| d.join(p)).unwrap_or_else(|_| p.to_owned()) };
        // The folder resolved (links and `..`), the last component as written.
        match (p.parent().and_then(|d| std::fs::canonicalize(d).ok()), p.file_name()) {
            (Some(d), Some(n)) => d.join(n),
            _ => p,
        }
    };
    let target = absolute(out);
    for input in inputs {
        let input = std::fs::canonicalize(input).unwrap_or_else(|_| absolute(input));
        if target == input || target.starts_with(&input) {
            return Err(format!("{flag} {}: lies inside {}, which this command reads; write somewhere else", out.display(), input.display()));
        }
    }
    Ok(())
}

/// A temporary file beside `path` that no other run uses (`.NAME.PID.N.tmp`, created
/// exclusively), for writing `path` whole and renaming it into place.
pub fn temp_beside(path: &Path) -> std::io::Result<(PathBuf, std::fs::File)> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    loop {
        let tmp = dir.join(format!(".{name}.{}.{}.tmp", std::process::id(), N.fetch_add(1, Ordering::Relaxed)));
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Writes `path` whole: into [`temp_beside`], synced to the disk, then renamed over it; the
/// temporary file is removed when anything fails. Every file liftcell writes whole goes
/// through here or [`replace_whole`].
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>) -> std::io::Result<()> {
    write_whole(path, write, true)
}

/// [`write_atomic`] without waiting for the disk: for a file rewritten after every episode (a
/// checkpoint), where a crash may lose the newest but never leaves a torn one.
pub fn replace_whole(path: &Path, write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>) -> std::io::Result<()> {
    write_whole(path, write, false)
}

fn write_whole(path: &Path, write: impl FnOnce(&mut std::fs::File) -> std::io::Result<()>, durable: bool) -> std::io::Result<()> {
    let (tmp, mut f) = temp_beside(path)?;
    let done = write(&mut f).and_then(|_| if durable { f.sync_all() } else { Ok(()) }).and_then(|_| {
        drop(f);
        std::fs::rename(&tmp, path)
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// The folder a run's results are written into before they are moved into place.
pub const STAGING_DIR: &str = ".staging";

/// Writes a set of result files all or nothing: `write` fills a staging folder inside `out`,
/// and only when it has written everything are its entries moved over their namesakes in
/// `out` (a rename on one filesystem needs no space). If writing fails — a full disk, a
/// write error — the staging folder is removed and every earlier file of `out` is as it was.
pub fn write_staged<T>(out: &Path, write: impl FnOnce(&Path) -> Result<T, StudyError>) -> Result<T, StudyError> {
    let staging = out.join(STAGING_DIR);
    let io = |path: &Path, e: std::io::Error| StudyError::Io { path: path.to_owned(), source: e };
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(|e| io(&staging, e))?;
    }
    std::fs::create_dir_all(&staging).map_err(|e| io(&staging, e))?;
    let value = match write(&staging) {
        Ok(v) => v,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let entries: Vec<std::path::PathBuf> = std::fs::read_dir(&staging).map_err(|e| io(&staging, e))?.flatten().map(|e| e.path()).collect();
    for from in entries {
        let Some(name) = from.file_name() else { continue };
        let to = out.join(name);
        if from.is_dir() && to.is_dir() {
            // A folder of results (the learners) is replaced whole: no stale file of an
            // earlier run stays beside the new ones.
            std::fs::remove_dir_all(&to).map_err(|e| io(&to, e))?;
        }
        std::fs::rename(&from, &to).map_err(|e| io(&to, e))?;
    }
    std::fs::remove_dir_all(&staging).map_err(|e| io(&staging, e))?;
    Ok(value)
}

/// What marks a folder as holding a run's results.
pub fn holds_a_run(dir: &Path) -> bool {
    ["summary.json", "episodes.csv", "checkpoints", "report.md"].iter().any(|f| dir.join(f).exists())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollouts::testing::{record, run};

    /// A roll-out a fault stopped early holds fewer records than `episodes`; the
    /// summary and every figure are still written (the panic "len is 1 but the index is 1").
    #[test]
    fn a_roll_out_stopped_early_still_gets_its_summary_and_figures() {
        let mut records: Vec<EpisodeRecord> = (0..10).map(|e| record(0, e, e % 2 == 0)).collect();
        records.push(record(1, 0, true));
        let result = RunResult { stopped: vec![(1, "link lost".into())], ..run(records, 2, 10) };
        let dir = std::env::temp_dir().join(format!("liftcell-stopped-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = summarise(&result, 3, 0.0);
        assert_eq!(s.stopped.len(), 1);
        write_success_plot(&dir.join("success"), &result, 3).unwrap();
        write_experiment_figures(&dir, std::slice::from_ref(&result), 3).unwrap();
        assert!(dir.join("success.png").is_file() && dir.join("fig_success.png").is_file());
    }

    /// Staged results are all or nothing — a write that fails leaves every earlier
    /// file as it was and no staging folder behind; one that succeeds replaces a results
    /// folder whole (no stale file of an earlier run stays).
    #[test]
    fn staged_results_are_all_or_nothing() {
        let out = std::env::temp_dir().join(format!("liftcell-staged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(out.join("learners")).unwrap();
        std::fs::write(out.join("summary.json"), "old").unwrap();
        std::fs::write(out.join("learners/rollout-1.json"), "stale").unwrap();
        let failed = write_staged(&out, |dir| {
            std::fs::write(dir.join("summary.json"), "new").unwrap();
            Err::<(), _>(StudyError::Io { path: dir.join("episodes.csv"), source: std::io::Error::other("No space left on device") })
        });
        assert!(failed.is_err());
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "old");
        assert!(!out.join(STAGING_DIR).exists());
        write_staged(&out, |dir| {
            std::fs::write(dir.join("summary.json"), "new").unwrap();
            std::fs::create_dir_all(dir.join("learners")).unwrap();
            std::fs::write(dir.join("learners/rollout-0.json"), "fresh").map_err(|e| StudyError::Io { path: dir.to_owned(), source: e })
        })
        .unwrap();
        assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "new");
        assert!(out.join("learners/rollout-0.json").is_file());
        assert!(!out.join("learners/rollout-1.json").exists(), "a stale learner file stayed");
    }
}
