//! Action selection: ε-greedy where **ε is the probability of the greedy action** (thesis
//! 5-3), with the outer loop's "middle of the tied set" tie-break.

use rand::Rng;

/// How to pick among actions that share the greatest value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TieBreak {
    /// The middle action of the tied set, `tied[(len − 1)/2]` (the outer loop, thesis 5-3):
    /// with an untouched table the first pick is halfway up the force range.
    Middle,
    /// Uniformly at random among the tied actions.
    Random,
    /// The lowest tied action (a first-maximum argmax).
    Lowest,
}

/// The greedy action among `values[lo..=hi]` (indices are absolute).
pub fn greedy(values: &[f64], lo: usize, hi: usize, tie: TieBreak, rng: &mut impl Rng) -> usize {
    let best = values[lo..=hi].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let tied: smallvec::SmallVec = (lo..=hi).filter(|&a| values[a] == best).collect();
    match tie {
        TieBreak::Middle => tied[(tied.len() - 1) / 2],
        TieBreak::Random => tied[rng.random_range(0..tied.len())],
        TieBreak::Lowest => tied[0],
    }
}

/// ε-greedy choice over `values[lo..=hi]`: the greedy action with probability `epsilon`,
/// otherwise one of the *other* allowed actions uniformly, so that `P(greedy) = ε` exactly.
/// Returns the action and whether it was greedy.
pub fn epsilon_greedy(values: &[f64], lo: usize, hi: usize, epsilon: f64, tie: TieBreak, rng: &mut impl Rng) -> (usize, bool) {
    let g = greedy(values, lo, hi, tie, rng);
    let explore = rng.random::<f64>() >= epsilon;
    if !explore || lo == hi {
        return (g, true);
    }
    // Pick among the hi − lo actions that are not `g`.
    let mut a = lo + rng.random_range(0..(hi - lo));
    if a >= g {
        a += 1;
    }
    // An exploratory pick that ties the maximum is a greedy action all the same (it matters to
    // Watkins's cut, which only an action below the maximum should trigger).
    (a, values[a] == values[g])
}

/// A tiny inline vector, so tie sets never allocate in the control loop.
mod smallvec {
    /// Up to 64 indices on the stack (action spaces are far smaller); more spill to the heap.
    pub struct SmallVec {
        len: usize,
        inline: [usize; 64],
        spill: Vec<usize>,
    }

    impl FromIterator<usize> for SmallVec {
        fn from_iter<I: IntoIterator<Item = usize>>(iter: I) -> Self {
            let mut v = SmallVec { len: 0, inline: [0; 64], spill: Vec::new() };
            for x in iter {
                if v.len < 64 {
                    v.inline[v.len] = x;
                } else {
                    v.spill.push(x);
                }
                v.len += 1;
            }
            v
        }
    }

    impl SmallVec {
        pub fn len(&self) -> usize {
            self.len
        }
    }

    impl std::ops::Index<usize> for SmallVec {
        type Output = usize;
        fn index(&self, i: usize) -> &usize {
            if i < 64 { &self.inline[i] } else { &self.spill[i - 64] }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn an_exploratory_pick_that_ties_the_maximum_is_labelled_greedy() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        // All tied: every pick is greedy, even from the exploring branch (ε = 0).
        for _ in 0..20 {
            assert!(epsilon_greedy(&[1.0, 1.0, 1.0], 0, 2, 0.0, TieBreak::Lowest, &mut rng).1);
        }
        // One best: the exploring branch picks a lower one and says so.
        for _ in 0..20 {
            let (a, greedy) = epsilon_greedy(&[0.0, 2.0, 0.0], 0, 2, 0.0, TieBreak::Lowest, &mut rng);
            assert!(a != 1 && !greedy);
        }
    }

    #[test]
    fn ties_go_to_the_middle_of_the_tied_set() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let flat = [1.0; 20];
        assert_eq!(greedy(&flat, 0, 19, TieBreak::Middle, &mut rng), 9);
        let five = [1.0; 5];
        assert_eq!(greedy(&five, 0, 4, TieBreak::Middle, &mut rng), 2);
        // Only the tied actions count: {2, 6, 7} → 6.
        let v = [0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 3.0, 3.0];
        assert_eq!(greedy(&v, 0, 7, TieBreak::Middle, &mut rng), 6);
        // Restricted ranges use absolute indices.
        assert_eq!(greedy(&flat, 4, 6, TieBreak::Middle, &mut rng), 5);
    }

    #[test]
    fn epsilon_is_the_probability_of_the_greedy_action() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let mut v = [0.0; 10];
        v[3] = 1.0;
        let n = 200_000;
        for eps in [0.0, 0.3, 0.9, 1.0] {
            let mut greedy_count = 0;
            let mut counts = [0usize; 10];
            for _ in 0..n {
                let (a, was_greedy) = epsilon_greedy(&v, 0, 9, eps, TieBreak::Middle, &mut rng);
                assert_eq!(was_greedy, a == 3);
                counts[a] += 1;
                greedy_count += usize::from(a == 3);
            }
            let p = greedy_count as f64 / n as f64;
            assert!((p - eps).abs() < 0.01, "eps {eps}: P(greedy) = {p}");
            if eps < 1.0 {
                // Exploration is uniform over the other nine actions.
                let expected = (1.0 - eps) * n as f64 / 9.0;
                for (a, &c) in counts.iter().enumerate().filter(|(a, _)| *a != 3) {
                    assert!((c as f64 - expected).abs() < 0.05 * expected + 50.0, "action {a}: {c} vs {expected}");
                }
            }
        }
    }

    #[test]
    fn a_single_allowed_action_is_always_taken() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let v = [0.0, 5.0, 1.0];
        for _ in 0..100 {
            assert_eq!(epsilon_greedy(&v, 2, 2, 0.0, TieBreak::Random, &mut rng), (2, true));
        }
    }
}
