//! The thesis's claims (its chapter 8), each measured with a confidence: a percentile
//! bootstrap over roll-outs, and a verdict that says only what the interval says.
//!
//! A claim compares one statistic of the study (a difference between two algorithms, a
//! window's mean, the best window of the mean curve) against a bound. The statistic is
//! computed on the study's roll-outs (all seeds pooled), and again on each of `resamples`
//! bootstrap samples that draw each algorithm's roll-outs with replacement, independently of
//! the other algorithm's; the 2.5 % and 97.5 % quantiles of those make the 95 % interval.
//! The verdict: **holds** when the interval lies wholly on the claimed side of the bound,
//! **contradicted** when it lies wholly on the other side, **inconclusive** when it straddles.
//! Nothing here is tuned per claim: the bounds are the thesis's words read once, in
//! docs/design.md §8 "The claims".
//!
//! ```
//! use liftcell_study::claims::{bootstrap_interval, Verdict, Test};
//! // The mean of 0..10 is 4.5; its 95 % interval is around it.
//! let x: Vec<f64> = (0..10).map(f64::from).collect();
//! let i = bootstrap_interval(&[x.len()], 2000, 7, |idx| idx[0].iter().map(|&k| x[k]).sum::<f64>() / idx[0].len() as f64);
//! assert!(i.lo < 4.5 && 4.5 < i.hi);
//! assert_eq!(Test::Above(0.0).verdict(&i), Verdict::Holds);
//! ```

use crate::rollouts::{RunResult, moving_average, sequences, success_of};
use liftcell_core::episode::EpisodeRecord;
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::Protocol;
use rand::{Rng, SeedableRng};
use serde::Serialize;

/// Bootstrap resamples per claim.
pub const RESAMPLES: usize = 2000;
/// The bootstrap's seed: the same study gives the same intervals.
pub const BOOTSTRAP_SEED: u64 = 0x11F7_C1A1;

/// A statistic's value on the study and its 95 % bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The statistic on the study's roll-outs as they are.
    pub value: f64,
    /// 2.5 % quantile of the bootstrap distribution.
    pub lo: f64,
    /// 97.5 % quantile.
    pub hi: f64,
}

/// What the interval says of a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// The interval lies wholly on the claimed side.
    Holds,
    /// The interval lies wholly on the other side.
    Contradicted,
    /// The interval straddles the bound.
    Inconclusive,
}

impl Verdict {
    /// The word in the report.
    pub fn word(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::Contradicted => "contradicted",
            Verdict::Inconclusive => "inconclusive",
        }
    }
}

/// The side of a bound a claim puts its statistic on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Test {
    /// The statistic is above the bound.
    Above(f64),
    /// The statistic is below the bound.
    Below(f64),
    /// The statistic is within `[lo, hi]` ("about", "similar").
    Within(f64, f64),
}

impl Test {
    /// The verdict of an interval.
    pub fn verdict(self, i: &Interval) -> Verdict {
        if !(i.lo.is_finite() && i.hi.is_finite()) {
            return Verdict::Inconclusive;
        }
        match self {
            Test::Above(b) if i.lo > b => Verdict::Holds,
            Test::Above(b) if i.hi < b => Verdict::Contradicted,
            Test::Below(b) if i.hi < b => Verdict::Holds,
            Test::Below(b) if i.lo > b => Verdict::Contradicted,
            Test::Within(a, b) if a <= i.lo && i.hi <= b => Verdict::Holds,
            Test::Within(a, b) if i.hi < a || i.lo > b => Verdict::Contradicted,
            _ => Verdict::Inconclusive,
        }
    }

    /// The bound as the report prints it, with `unit` scaling (100 for percentages).
    pub fn describe(self, scale: f64, unit: &str) -> String {
        match self {
            Test::Above(b) => format!("> {}{unit}", trim(b * scale)),
            Test::Below(b) => format!("< {}{unit}", trim(b * scale)),
            Test::Within(a, b) => format!("in [{}, {}]{unit}", trim(a * scale), trim(b * scale)),
        }
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// The percentile bootstrap: `groups[g]` items in group `g` (an algorithm's roll-outs);
/// `statistic(idx)` gets, for each group, the indices of one sample (the identity for the
/// value itself) and returns the statistic. Non-finite resamples are left out of the
/// quantiles (all of them non-finite gives a NaN interval).
pub fn bootstrap_interval(groups: &[usize], resamples: usize, seed: u64, statistic: impl Fn(&[Vec<usize>]) -> f64) -> Interval {
    let identity: Vec<Vec<usize>> = groups.iter().map(|&n| (0..n).collect()).collect();
    let value = statistic(&identity);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut stats: Vec<f64> = Vec::with_capacity(resamples);
    let mut idx: Vec<Vec<usize>> = groups.iter().map(|&n| vec![0; n]).collect();
    for _ in 0..resamples {
        for (sample, &n) in idx.iter_mut().zip(groups) {
            for k in sample.iter_mut() {
                *k = rng.random_range(0..n.max(1));
            }
        }
        let v = statistic(&idx);
        if v.is_finite() {
            stats.push(v);
        }
    }
    if stats.is_empty() || groups.contains(&0) {
        return Interval { value, lo: f64::NAN, hi: f64::NAN };
    }
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| {
        // Linear interpolation between order statistics (numpy's default quantile).
        let h = p * (stats.len() - 1) as f64;
        let (a, b) = (h.floor() as usize, h.ceil() as usize);
        stats[a] + (h - a as f64) * (stats[b] - stats[a])
    };
    Interval { value, lo: q(0.025), hi: q(0.975) }
}

/// One algorithm's roll-outs, every seed pooled: each a sequence of the episodes that count
/// (faults left out, as every window of the summary).
pub struct Rollouts<'a> {
    /// The algorithm.
    pub algorithm: Algorithm,
    /// One sequence per roll-out.
    pub seqs: Vec<Vec<&'a EpisodeRecord>>,
}

impl<'a> Rollouts<'a> {
    /// The roll-outs of `runs` (one per seed) of one algorithm.
    pub fn of(runs: &[&'a RunResult]) -> Option<Self> {
        let algorithm = runs.first()?.algorithm;
        Some(Self { algorithm, seqs: runs.iter().flat_map(|r| sequences(r, None)).collect() })
    }

    /// Mean over the sampled roll-outs of each one's mean `metric` over episodes `range`.
    fn range_mean(&self, idx: &[usize], range: std::ops::Range<usize>, metric: fn(&EpisodeRecord) -> f64) -> f64 {
        let per: Vec<f64> = idx
            .iter()
            .filter_map(|&k| {
                let s = &self.seqs[k];
                let part = &s[range.start.min(s.len())..range.end.min(s.len())];
                (!part.is_empty()).then(|| part.iter().map(|x| metric(x)).sum::<f64>() / part.len() as f64)
            })
            .collect();
        if per.is_empty() { f64::NAN } else { per.iter().sum::<f64>() / per.len() as f64 }
    }

    /// The best `window`-episode moving average of the sampled roll-outs' mean success curve.
    fn best_window(&self, idx: &[usize], window: usize) -> f64 {
        let curves: Vec<Vec<f64>> = idx.iter().map(|&k| moving_average(&self.seqs[k].iter().map(|x| success_of(x)).collect::<Vec<_>>(), window)).collect();
        let len = curves.iter().map(Vec::len).max().unwrap_or(0);
        (0..len)
            .filter_map(|e| {
                let v: Vec<f64> = curves.iter().filter_map(|c| c.get(e).copied()).filter(|v| v.is_finite()).collect();
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            })
            .fold(f64::NAN, f64::max)
    }

    fn episodes(&self) -> usize {
        self.seqs.iter().map(Vec::len).max().unwrap_or(0)
    }
}

/// One row of the claims table.
#[derive(Debug, Clone, Serialize)]
pub struct ClaimRow {
    /// The claim, in the thesis's terms.
    pub claim: String,
    /// Where the thesis makes it.
    pub source: &'static str,
    /// The thesis's figure.
    pub thesis: String,
    /// What the statistic is.
    pub statistic: String,
    /// Ours, with its interval (in the statistic's unit).
    pub ours: Interval,
    /// The bound and its side.
    pub test: Test,
    /// Printing scale of the statistic (100 for success fractions, shown in %).
    pub scale: f64,
    /// Printing unit after scaling.
    pub unit: &'static str,
    /// The verdict.
    pub verdict: Verdict,
    /// Roll-outs behind each side of the statistic.
    pub rollouts: Vec<usize>,
}

/// The margin of a "does not improve" claim: a tenth of what one failure costs in the metric
/// (success: 1 → 0.1; r0: the failure reward −10 → 1; J: the inner failure reward −1000 → 100).
pub const NO_IMPROVEMENT_SHARE: f64 = 0.1;
/// "About X %": within this many points of X.
pub const ABOUT_POINTS: f64 = 0.05;
/// "Similar": the difference within this share of the two algorithms' pooled mean.
pub const SIMILAR_SHARE: f64 = 0.1;

fn success(x: &EpisodeRecord) -> f64 {
    success_of(x)
}
fn r0(x: &EpisodeRecord) -> f64 {
    x.learning.r0
}
fn j(x: &EpisodeRecord) -> f64 {
    x.learning.j
}
fn j_force(x: &EpisodeRecord) -> f64 {
    x.learning.j_force
}

/// The claims that this study's algorithms and protocol can measure, in the thesis's order.
/// `window` is the study's success window (30 in simulation, 10 in the real-world protocol);
/// the first and last windows are the first and last `window` episodes.
pub fn claims(runs: &[Rollouts<'_>], protocol: Protocol, window: usize, resamples: usize) -> Vec<ClaimRow> {
    let get = |a: Algorithm| runs.iter().find(|r| r.algorithm == a && !r.seqs.is_empty());
    let mut rows = Vec::new();
    // As the summary's windows: never longer than the roll-outs.
    let longest = runs.iter().flat_map(|r| r.seqs.iter().map(Vec::len)).max().unwrap_or(0);
    let w = window.min(longest).max(1);
    let first = 0..w;
    let one = |r: &Rollouts<'_>, stat: &dyn Fn(&Rollouts<'_>, &[usize]) -> f64| {
        bootstrap_interval(&[r.seqs.len()], resamples, BOOTSTRAP_SEED, |idx| stat(r, &idx[0]))
    };
    let two = |a: &Rollouts<'_>, b: &Rollouts<'_>, stat: &dyn Fn(&Rollouts<'_>, &[usize]) -> f64| {
        bootstrap_interval(&[a.seqs.len(), b.seqs.len()], resamples, BOOTSTRAP_SEED, |idx| stat(a, &idx[0]) - stat(b, &idx[1]))
    };
    let improvement = |metric: fn(&EpisodeRecord) -> f64| {
        move |r: &Rollouts<'_>, idx: &[usize]| {
            let n = r.episodes();
            r.range_mean(idx, n.saturating_sub(w)..n, metric) - r.range_mean(idx, 0..w, metric)
        }
    };
    #[allow(clippy::too_many_arguments, reason = "one row of the claims table: each argument is one of its columns")]
    fn row(
        claim: &str,
        source: &'static str,
        thesis: &str,
        statistic: String,
        ours: Interval,
        test: Test,
        scale: f64,
        unit: &'static str,
        rollouts: Vec<usize>,
    ) -> ClaimRow {
        ClaimRow { claim: claim.into(), source, thesis: thesis.into(), statistic, verdict: test.verdict(&ours), ours, test, scale, unit, rollouts }
    }
    match protocol {
        Protocol::RealWorld => {
            if let Some(l) = get(Algorithm::Lift) {
                let n = l.episodes();
                let i = one(l, &|r, idx| r.range_mean(idx, n.saturating_sub(w)..n, success));
                rows.push(row(
                    &format!("The real-world protocol's last {w} episodes succeed about 96.7 % of the time"),
                    "§8-2",
                    "96.7 ± 4.7 %",
                    format!("LIFT's mean success over the last {w} episodes"),
                    i,
                    Test::Within(0.967 - ABOUT_POINTS, (0.967 + ABOUT_POINTS).min(1.0)),
                    100.0,
                    " %",
                    vec![l.seqs.len()],
                ));
            }
        }
        Protocol::Simulation => {
            let lift = get(Algorithm::Lift);
            let flat = get(Algorithm::FlatQLambda);
            let bare = get(Algorithm::LiftNoAssumptions);
            if let (Some(l), Some(f)) = (lift, flat) {
                let i = two(l, f, &|r, idx| r.range_mean(idx, first.clone(), success));
                rows.push(row(
                    &format!("LIFT's first {w} episodes succeed more often than flat Q(λ)'s"),
                    "§8-1-1",
                    "67.7 ± 8.6 % against 43.3 ± 8.6 %",
                    format!("LIFT − flat Q(λ), mean success over episodes 1–{w}"),
                    i,
                    Test::Above(0.0),
                    100.0,
                    " points",
                    vec![l.seqs.len(), f.seqs.len()],
                ));
            }
            if let Some(f) = flat {
                let i = one(f, &improvement(success));
                rows.push(row(
                    "Flat Q(λ)'s success rate does not improve",
                    "§8-1-1",
                    "43.3 ± 8.6 % first, best 52.3 ± 18.1 %",
                    format!("flat Q(λ): last {w} − first {w} episodes' mean success"),
                    i,
                    Test::Below(NO_IMPROVEMENT_SHARE),
                    100.0,
                    " points",
                    vec![f.seqs.len()],
                ));
            }
            if let (Some(l), Some(b)) = (lift, bare) {
                let n = 150.min(l.episodes().max(b.episodes()));
                let i = two(l, b, &|r, idx| r.range_mean(idx, 0..n, success));
                rows.push(row(
                    &format!("Over episodes 1–{n} LIFT succeeds more often with its assumptions than without"),
                    "§8-1-2",
                    "\"significantly higher\" (figure 8-4)",
                    format!("LIFT − LIFT without assumptions, mean success over episodes 1–{n}"),
                    i,
                    Test::Above(0.0),
                    100.0,
                    " points",
                    vec![l.seqs.len(), b.seqs.len()],
                ));
            }
            if let Some(l) = lift {
                let i = one(l, &|r, idx| r.best_window(idx, w));
                rows.push(row(
                    "LIFT's best window reaches about 96 %",
                    "§8-1-1",
                    "96.3 ± 2.3 % (episodes 240–246)",
                    format!("LIFT's best {w}-episode moving average of the mean success curve"),
                    i,
                    Test::Within(0.963 - ABOUT_POINTS, (0.963 + ABOUT_POINTS).min(1.0)),
                    100.0,
                    " %",
                    vec![l.seqs.len()],
                ));
            }
            if let (Some(l), Some(b)) = (lift, bare) {
                let i = two(l, b, &|r, idx| r.best_window(idx, w));
                rows.push(row(
                    "Without assumptions the best window stays below LIFT's",
                    "§8-1-2",
                    "89.3 ± 5.3 % against 96.3 ± 2.3 %",
                    format!("LIFT − LIFT without assumptions, best {w}-episode moving average"),
                    i,
                    Test::Above(0.0),
                    100.0,
                    " points",
                    vec![l.seqs.len(), b.seqs.len()],
                ));
            }
            if let Some(l) = lift {
                for (name, metric) in [("r0", r0 as fn(&EpisodeRecord) -> f64), ("J", j)] {
                    let i = one(l, &improvement(metric));
                    rows.push(row(
                        &format!("{name} improves with LIFT"),
                        "§8-1-1",
                        "figure 8-1a/b: the mean rises",
                        format!("LIFT: last {w} − first {w} episodes' mean {name}"),
                        i,
                        Test::Above(0.0),
                        1.0,
                        "",
                        vec![l.seqs.len()],
                    ));
                }
            }
            if let Some(f) = flat {
                for (name, metric, failure) in
                    [("r0", r0 as fn(&EpisodeRecord) -> f64, liftcell_core::learn::OUTER_FAILURE_REWARD), ("J", j, liftcell_core::learn::INNER_FAILURE_REWARD)]
                {
                    let i = one(f, &improvement(metric));
                    rows.push(row(
                        &format!("{name} does not improve with flat Q(λ)"),
                        "§8-1-1",
                        "figure 8-1a/b: the mean stays",
                        format!("flat Q(λ): last {w} − first {w} episodes' mean {name}"),
                        i,
                        Test::Below(NO_IMPROVEMENT_SHARE * failure.abs()),
                        1.0,
                        "",
                        vec![f.seqs.len()],
                    ));
                }
            }
            if let (Some(l), Some(f)) = (lift, flat) {
                let all = 0..usize::MAX;
                let pooled = {
                    let a = l.range_mean(&(0..l.seqs.len()).collect::<Vec<_>>(), all.clone(), j_force);
                    let b = f.range_mean(&(0..f.seqs.len()).collect::<Vec<_>>(), all.clone(), j_force);
                    0.5 * (a + b)
                };
                let m = SIMILAR_SHARE * pooled.abs();
                let i = two(l, f, &|r, idx| r.range_mean(idx, all.clone(), j_force));
                rows.push(row(
                    "J_force is similar for LIFT and flat Q(λ)",
                    "§8-1-1",
                    "figure 8-1c: \"both perform equally well\"",
                    "LIFT − flat Q(λ), mean J_force over all episodes".into(),
                    i,
                    Test::Within(-m, m),
                    1.0,
                    "",
                    vec![l.seqs.len(), f.seqs.len()],
                ));
            }
        }
    }
    rows
}

/// How the claims table was computed, for the report.
pub fn method(resamples: usize) -> String {
    format!(
        "Each interval is a 95 % percentile bootstrap over roll-outs ({resamples} resamples, fixed seed; every seed's roll-outs pooled; \
         the two sides of a difference resampled independently). A claim **holds** when its interval lies wholly on the claimed side \
         of the bound, is **contradicted** when it lies wholly on the other side and is **inconclusive** when it straddles the bound. \
         The bounds read the thesis's words once for all studies: \"above\"/\"below\" against 0; \"does not improve\" as less than a \
         tenth of one failure's cost (success 10 points, r0 1, J 100); \"about X %\" as within {:.0} points of X; \"similar\" as \
         within {:.0} % of the two algorithms' pooled mean. Nothing was tuned to turn a verdict: each is what was measured.",
        ABOUT_POINTS * 100.0,
        SIMILAR_SHARE * 100.0
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bootstrap_interval_of_a_known_mean_covers_it_and_shrinks_with_the_sample() {
        // Bernoulli(0.5) outcomes: the mean's standard error is 0.5/√n, so the 95 % interval
        // is about ±1.96·0.5/√n around the sample mean.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in [30usize, 300, 3000] {
            let x: Vec<f64> = (0..n).map(|_| f64::from(u8::from(rng.random::<bool>()))).collect();
            let mean = |idx: &[Vec<usize>]| idx[0].iter().map(|&k| x[k]).sum::<f64>() / idx[0].len() as f64;
            let i = bootstrap_interval(&[n], 2000, 1, mean);
            let half = 1.96 * 0.5 / (n as f64).sqrt();
            assert!(i.lo < i.value && i.value < i.hi);
            assert!(((i.hi - i.lo) / 2.0 - half).abs() < 0.25 * half, "n = {n}: half-width {} against {half}", (i.hi - i.lo) / 2.0);
        }
    }

    #[test]
    fn a_constant_sample_has_a_point_interval_and_a_difference_interval_separates_two_groups() {
        let a = [1.0; 10];
        let i = bootstrap_interval(&[10], 500, 1, |idx| idx[0].iter().map(|&k| a[k]).sum::<f64>() / 10.0);
        assert_eq!((i.value, i.lo, i.hi), (1.0, 1.0, 1.0));
        let lo: Vec<f64> = (0..20).map(|k| f64::from(k % 2)).collect(); // mean 0.5
        let hi: Vec<f64> = (0..20).map(|k| 2.0 + f64::from(k % 2)).collect(); // mean 2.5
        let m = |v: &[f64], idx: &[usize]| idx.iter().map(|&k| v[k]).sum::<f64>() / idx.len() as f64;
        let d = bootstrap_interval(&[20, 20], 2000, 1, |idx| m(&hi, &idx[0]) - m(&lo, &idx[1]));
        assert_eq!(d.value, 2.0);
        assert!(d.lo > 1.5 && d.hi < 2.5, "{d:?}");
        assert_eq!(Test::Above(0.0).verdict(&d), Verdict::Holds);
        assert_eq!(Test::Below(0.0).verdict(&d), Verdict::Contradicted);
        assert_eq!(Test::Above(2.0).verdict(&d), Verdict::Inconclusive);
        assert_eq!(Test::Within(1.0, 3.0).verdict(&d), Verdict::Holds);
        assert_eq!(Test::Within(3.0, 4.0).verdict(&d), Verdict::Contradicted);
    }

    #[test]
    fn the_same_data_gives_the_same_interval() {
        let x: Vec<f64> = (0..17).map(|k| f64::from(k * k % 7)).collect();
        let f = |idx: &[Vec<usize>]| idx[0].iter().map(|&k| x[k]).sum::<f64>();
        assert_eq!(bootstrap_interval(&[17], 300, 5, f), bootstrap_interval(&[17], 300, 5, f));
    }

    #[test]
    fn a_study_without_roll_outs_is_inconclusive_not_a_panic() {
        let i = bootstrap_interval(&[0], 100, 1, |_| f64::NAN);
        assert_eq!(Test::Above(0.0).verdict(&i), Verdict::Inconclusive);
    }
}
