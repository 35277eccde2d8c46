//! The metrics of a run: moving averages, windows, force efficiency and `summary.json`.

use super::RunResult;
use liftcell_core::episode::EpisodeRecord;
use serde::Serialize;

/// Mean and standard deviation (population) of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation over roll-outs.
    pub std: f64,
}

impl MeanStd {
    /// Of `values` (NaN mean for an empty set).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Self { mean, std: var.sqrt() }
    }
}

/// The best moving-average window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BestWindow {
    /// Mean over roll-outs at the best episode.
    pub mean: f64,
    /// Standard deviation over roll-outs there.
    pub std: f64,
    /// The episode (0-based) the best window ends at.
    pub episode: usize,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Algorithm name.
    pub algorithm: String,
    /// Roll-outs.
    pub rollouts: usize,
    /// Episodes per roll-out.
    pub episodes: usize,
    /// Seed.
    pub seed: u64,
    /// The window figures over every episode.
    #[serde(flatten)]
    pub figures: Figures,
    /// Draws skipped because vision could not measure the object (see `skipped.csv`).
    pub skipped_episodes: usize,
    /// Episodes a hardware fault ended (`fault`, `link_lost`): in `episodes.csv`, but left out
    /// of learning and of every window and rate here.
    pub faulted_episodes: usize,
    /// Wall-clock seconds of the run.
    pub wall_s: f64,
    /// Simulated seconds over all roll-outs.
    pub simulated_s: f64,
    /// Roll-outs stopped early by a backend fault (link lost), with the reason.
    pub stopped: Vec<(usize, String)>,
    /// The published result the scene reproduces (`experiment.reference`), if it names one.
    pub reference: Option<String>,
    /// The same figures per food type, over each type's own sequence of objects (the `k`-th
    /// lettuce of a roll-out, …). One entry for a single-type feed.
    pub per_type: Vec<TypeSummary>,
}

/// Applied force over the minimal holding force, pooled over the successful episodes of all
/// roll-outs.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ForceEfficiency {
    /// Mean ratio over every successful episode.
    pub mean: f64,
    /// Share of the successful episodes within 1.25× of their minimum.
    pub within_1_25: f64,
    /// The mean over the successful episodes of the last window.
    pub last_window_mean: f64,
    /// The share within 1.25× in the last window.
    pub last_window_within_1_25: f64,
}

impl ForceEfficiency {
    fn of(seqs: &[Vec<&EpisodeRecord>], window: usize) -> Self {
        let figures = |xs: &mut dyn Iterator<Item = &&EpisodeRecord>| {
            let ratios: Vec<f64> = xs.filter(|x| x.held()).filter_map(|x| x.min_force_n.map(|m| x.mean_force_n / m)).collect();
            if ratios.is_empty() {
                return (f64::NAN, f64::NAN);
            }
            let n = ratios.len() as f64;
            (ratios.iter().sum::<f64>() / n, ratios.iter().filter(|&&r| r <= 1.25).count() as f64 / n)
        };
        let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
        let window = window.min(len);
        let (mean, within_1_25) = figures(&mut seqs.iter().flatten());
        let (last_window_mean, last_window_within_1_25) = figures(&mut seqs.iter().flat_map(|s| s[len - window..len].iter()));
        Self { mean, within_1_25, last_window_mean, last_window_within_1_25 }
    }
}

/// Success and force figures of one food type of the feed.
#[derive(Debug, Clone, Serialize)]
pub struct TypeSummary {
    /// Food type.
    pub food: String,
    /// Objects of this type per roll-out (mean).
    pub objects_per_rollout: f64,
    /// The window figures over this type's own sequence of objects (`success_window` is
    /// the run's, or fewer if a roll-out saw fewer objects of the type; the best window's
    /// `episode` counts this type's objects).
    #[serde(flatten)]
    pub figures: Figures,
}

/// The moving average of one roll-out's sequence: entry `e` is the mean of the finite values
/// among the `window` ending at `e`; NaN where the window is not yet full (`e < window − 1`)
/// or holds no finite value. A curve therefore starts at its first full window instead of
/// showing a one-episode "average".
pub fn moving_average(s: &[f64], window: usize) -> Vec<f64> {
    let window = window.max(1);
    (0..s.len())
        .map(|e| {
            if e + 1 < window {
                return f64::NAN;
            }
            let (sum, n) = s[e + 1 - window..=e].iter().filter(|x| x.is_finite()).fold((0.0, 0usize), |(a, n), x| (a + x, n + 1));
            if n == 0 { f64::NAN } else { sum / n as f64 }
        })
        .collect()
}

/// Mean and standard deviation over roll-outs of per-roll-out curves at each index (finite
/// values only; NaN where none is): `(index, mean, std)`.
pub fn across_rollouts(curves: &[Vec<f64>]) -> Vec<(f64, f64, f64)> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..len)
        .map(|e| {
            let ok: Vec<f64> = curves.iter().map(|c| c[e]).filter(|x| x.is_finite()).collect();
            let m = if ok.is_empty() { MeanStd { mean: f64::NAN, std: f64::NAN } } else { MeanStd::of(&ok) };
            (e as f64, m.mean, m.std)
        })
        .collect()
}

/// 1 for a held episode, 0 otherwise.
pub fn success_of(x: &EpisodeRecord) -> f64 {
    f64::from(u8::from(x.success))
}

/// Per-episode curve of a metric: each roll-out's `window`-episode moving average (NaN values,
/// e.g. the force ratio of a failed episode, left out of the average), then mean and
/// standard deviation over roll-outs at each episode: `(episode, mean, std)`, NaN before the
/// first full window.
pub fn metric_curve(result: &RunResult, window: usize, metric: impl Fn(&EpisodeRecord) -> f64) -> Vec<(f64, f64, f64)> {
    let curves: Vec<Vec<f64>> = sequences(result, None).iter().map(|s| moving_average(&s.iter().map(|x| metric(x)).collect::<Vec<_>>(), window)).collect();
    across_rollouts(&curves)
}

/// Per-roll-out success moving averages: `curves[r][e]` = mean success over the `window`
/// episodes ending at `e` (NaN before the first full window).
pub fn success_curves(result: &RunResult, window: usize) -> Vec<Vec<f64>> {
    sequences(result, None).iter().map(|seq| moving_average(&seq.iter().map(|x| success_of(x)).collect::<Vec<_>>(), window)).collect()
}

/// Each roll-out's records in order, optionally only one food type's. Episodes a fault
/// ended (a lost link, a non-finite reading) are left out: they are not outcomes of a grasp
/// (`episodes.csv` keeps them with their reason; the summary counts them).
pub fn sequences<'a>(result: &'a RunResult, food: Option<&str>) -> Vec<Vec<&'a EpisodeRecord>> {
    (result.first_rollout..result.first_rollout + result.rollouts)
        .map(|r| result.records.iter().filter(|x| x.rollout == r && !x.reason.is_fault() && food.is_none_or(|f| x.food == f)).collect())
        .collect()
}

/// The figures of a run, or of one food type's objects in it, over per-roll-out sequences of
/// episodes: mean ± std over roll-outs of the moving-average success and force ratio, and the
/// damage shares. One struct for `summary.json`'s top level and each of its `per_type`
/// entries, so the two cannot drift apart.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Figures {
    /// Moving-average window.
    pub success_window: usize,
    /// Success over the first window.
    pub success_first_window: MeanStd,
    /// Best moving-average success.
    pub success_best_window: BestWindow,
    /// Success over the last window.
    pub success_last_window: MeanStd,
    /// Mean grasp force / minimal holding force, held episodes of the last window.
    pub force_over_minimum: MeanStd,
    /// The same over the first window (learning should bring it down).
    pub force_over_minimum_first_window: MeanStd,
    /// Share of the episodes whose peak pad pressure passed the food's damage threshold.
    pub damage_rate: f64,
    /// The same over the last window.
    pub damage_rate_last_window: f64,
    /// Share of the episodes that bruised the food (a deformable food: yielded tissue past
    /// its `bruise_volume_mm3`; a rigid one: as `damage_rate`).
    pub bruise_rate: f64,
    /// The same over the last window.
    pub bruise_rate_last_window: f64,
    /// Applied / minimal force of every successful episode: how close to the least force
    /// that holds the cell squeezes.
    pub force_efficiency: ForceEfficiency,
}

/// First, best and last window, force ratio over the first and last window, and damage rates
/// (all, last window) of per-roll-out sequences, all of length ≥ `window` ≥ 1.
fn window_figures(seqs: &[Vec<&EpisodeRecord>], window: usize) -> Figures {
    let len = seqs.iter().map(Vec::len).min().unwrap_or(0);
    let nan = MeanStd { mean: f64::NAN, std: f64::NAN };
    let force_efficiency = ForceEfficiency::of(seqs, window);
    if len == 0 || window == 0 {
        return Figures {
            success_window: window,
            success_first_window: nan,
            success_best_window: BestWindow { mean: f64::NAN, std: f64::NAN, episode: 0 },
            success_last_window: nan,
            force_over_minimum: nan,
            force_over_minimum_first_window: nan,
            damage_rate: f64::NAN,
            damage_rate_last_window: f64::NAN,
            bruise_rate: f64::NAN,
            bruise_rate_last_window: f64::NAN,
            force_efficiency,
        };
    }
    // A roll-out stopped early by a fault may hold fewer episodes than the window.
    let window = window.min(len);
    let curves: Vec<Vec<f64>> = seqs.iter().map(|s| moving_average(&s.iter().map(|x| success_of(x)).collect::<Vec<_>>(), window)).collect();
    let at = |e: usize| MeanStd::of(&curves.iter().map(|c| c[e]).collect::<Vec<_>>());
    let first = at(window - 1);
    let last = at(len - 1);
    let best = (window - 1..len)
        .map(|e| (e, at(e)))
        .fold(None::<(usize, MeanStd)>, |acc, (e, m)| match acc {
            Some((_, b)) if b.mean >= m.mean => acc,
            _ => Some((e, m)),
        })
        .map(|(e, m)| BestWindow { mean: m.mean, std: m.std, episode: e })
        .unwrap_or(BestWindow { mean: 0.0, std: 0.0, episode: 0 });
    let force = |range: std::ops::Range<usize>| {
        let ratios: Vec<f64> = seqs
            .iter()
            .filter_map(|s| {
                let v: Vec<f64> = s[range.clone()].iter().filter(|x| x.held()).filter_map(|x| x.min_force_n.map(|m| x.mean_force_n / m)).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            })
            .collect();
        if ratios.is_empty() { nan } else { MeanStd::of(&ratios) }
    };
    let rate = |xs: &mut dyn Iterator<Item = &&EpisodeRecord>, of: fn(&EpisodeRecord) -> bool| {
        let (n, d) = xs.fold((0usize, 0usize), |(n, d), x| (n + 1, d + usize::from(of(x))));
        if n == 0 { f64::NAN } else { d as f64 / n as f64 }
    };
    let last_window = |of: fn(&EpisodeRecord) -> bool| rate(&mut seqs.iter().flat_map(|s| s[len - window..len].iter()), of);
    Figures {
        success_window: window,
        success_first_window: first,
        success_best_window: best,
        success_last_window: last,
        force_over_minimum: force(len - window..len),
        force_over_minimum_first_window: force(0..window),
        damage_rate: rate(&mut seqs.iter().flatten(), |x| x.damaged),
        damage_rate_last_window: last_window(|x| x.damaged),
        bruise_rate: rate(&mut seqs.iter().flatten(), |x| x.bruised),
        bruise_rate_last_window: last_window(|x| x.bruised),
        force_efficiency,
    }
}

/// Computes the summary of a run.
pub fn summarise(result: &RunResult, window: usize, wall_s: f64) -> Summary {
    let window = window.min(result.episodes).max(1);
    let per_type = result
        .food_types
        .iter()
        .map(|food| {
            let seqs = sequences(result, Some(food));
            let shortest = seqs.iter().map(Vec::len).min().unwrap_or(0);
            TypeSummary {
                food: food.clone(),
                objects_per_rollout: seqs.iter().map(Vec::len).sum::<usize>() as f64 / seqs.len().max(1) as f64,
                figures: window_figures(&seqs, window.min(shortest)),
            }
        })
        .collect();
    Summary {
        algorithm: result.algorithm.cli_name().to_owned(),
        rollouts: result.rollouts,
        episodes: result.episodes,
        seed: result.seed,
        figures: window_figures(&sequences(result, None), window),
        skipped_episodes: result.skipped.len(),
        faulted_episodes: result.records.iter().filter(|r| r.reason.is_fault()).count(),
        wall_s,
        simulated_s: result.simulated_s,
        stopped: result.stopped.clone(),
        reference: None,
        per_type,
    }
}
