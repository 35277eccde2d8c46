//! Tabular value functions and eligibility traces.
//!
//! [`SparseTraces`] keeps only the entries visited in the current episode, so a Q(λ) update
//! touches as many entries as the episode has ticks instead of the whole table (200,000
//! entries in the simulated experiment). [`DenseTraces`] is the textbook loop over every
//! entry; it is kept as the reference the sparse one is tested against, and for the benchmark.

/// A flat table of state-action values, `n_states × n_actions`, row-major by state.
/// Serialised sparsely: the value most entries hold, and the entries that differ from it
/// (a learner visits a few thousand of its 200,000 entries).
#[derive(Debug, Clone, PartialEq)]
pub struct QTable {
    values: Vec<f64>,
    n_actions: usize,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct SparseTable {
    n_states: usize,
    n_actions: usize,
    /// The value of every entry not listed.
    default: f64,
    /// `(index, value)` of the entries that differ.
    entries: Vec<(usize, f64)>,
}

impl serde::Serialize for QTable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // The most common value is the initial one of an unvisited entry.
        let default = self.values.first().copied().unwrap_or(0.0);
        let default = {
            let mut counts: Vec<(u64, usize)> = Vec::new();
            for v in self.values.iter().take(64).chain(std::iter::once(&default)) {
                match counts.iter_mut().find(|(b, _)| *b == v.to_bits()) {
                    Some(c) => c.1 += 1,
                    None => counts.push((v.to_bits(), 1)),
                }
            }
            counts.iter().max_by_key(|c| c.1).map_or(default, |c| f64::from_bits(c.0))
        };
        let entries = self.values.iter().enumerate().filter(|(_, v)| v.to_bits() != default.to_bits()).map(|(i, v)| (i, *v)).collect();
        SparseTable { n_states: self.n_states(), n_actions: self.n_actions, default, entries }.serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for QTable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let t = SparseTable::deserialize(d)?;
        let len = t
            .n_states
            .checked_mul(t.n_actions)
            .filter(|&n| n <= 100_000_000 && t.n_actions > 0)
            .ok_or_else(|| serde::de::Error::custom("table size out of range"))?;
        let mut values = vec![t.default; len];
        for (i, v) in t.entries {
            *values.get_mut(i).ok_or_else(|| serde::de::Error::custom(format!("entry {i} outside a table of {len}")))? = v;
        }
        Ok(Self { values, n_actions: t.n_actions })
    }
}

impl QTable {
    /// A table with every entry set to `init`.
    pub fn new(n_states: usize, n_actions: usize, init: f64) -> Self {
        Self { values: vec![init; n_states * n_actions], n_actions }
    }

    /// Number of actions per state.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.values.len() / self.n_actions
    }

    /// Flat index of `(state, action)`.
    pub fn index(&self, state: usize, action: usize) -> usize {
        state * self.n_actions + action
    }

    /// `Q(state, action)`.
    pub fn get(&self, state: usize, action: usize) -> f64 {
        self.values[self.index(state, action)]
    }

    /// Sets `Q(state, action)`.
    pub fn set(&mut self, state: usize, action: usize, value: f64) {
        let i = self.index(state, action);
        self.values[i] = value;
    }

    /// The values of one state's actions.
    pub fn row(&self, state: usize) -> &[f64] {
        &self.values[state * self.n_actions..(state + 1) * self.n_actions]
    }

    /// All values, flat.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// All values, flat, mutable.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// `max_{a in range} Q(state, a)`.
    pub fn max_in(&self, state: usize, range: std::ops::RangeInclusive<usize>) -> f64 {
        self.row(state)[range].iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Accumulating eligibility traces over a [`QTable`].
pub trait Traces {
    /// Forgets every trace (a new episode).
    fn clear(&mut self);
    /// `E(i) ← E(i) + 1`.
    fn accumulate(&mut self, index: usize);
    /// For every entry: `Q ← Q + α·δ·E`, then `E ← decay·E`.
    fn update_and_decay(&mut self, q: &mut QTable, alpha_delta: f64, decay: f64);
}

/// Traces stored as the list of visited entries (each once), in first-visit order.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SparseTraces {
    entries: Vec<(usize, f64)>,
}

impl SparseTraces {
    /// Number of non-zero traces.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True if no trace is set.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

impl Traces for SparseTraces {
    fn clear(&mut self) {
        self.entries.clear();
    }

    fn accumulate(&mut self, index: usize) {
        // Episodes are at most a few hundred ticks, so a linear scan beats hashing.
        match self.entries.iter_mut().find(|(i, _)| *i == index) {
            Some((_, e)) => *e += 1.0,
            None => self.entries.push((index, 1.0)),
        }
    }

    fn update_and_decay(&mut self, q: &mut QTable, alpha_delta: f64, decay: f64) {
        let values = q.values_mut();
        for (i, e) in &mut self.entries {
            values[*i] += alpha_delta * *e;
            *e *= decay;
        }
    }
}

/// Traces stored for every entry of the table: the reference implementation.
#[derive(Debug, Clone)]
pub struct DenseTraces {
    values: Vec<f64>,
}

impl DenseTraces {
    /// Zero traces for a table of `len` entries.
    pub fn new(len: usize) -> Self {
        Self { values: vec![0.0; len] }
    }
}

impl Traces for DenseTraces {
    fn clear(&mut self) {
        self.values.iter_mut().for_each(|e| *e = 0.0);
    }

    fn accumulate(&mut self, index: usize) {
        self.values[index] += 1.0;
    }

    fn update_and_decay(&mut self, q: &mut QTable, alpha_delta: f64, decay: f64) {
        for (qv, e) in q.values_mut().iter_mut().zip(&mut self.values) {
            *qv += alpha_delta * *e;
            *e *= decay;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn sparse_traces_equal_the_dense_reference_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut q_sparse = QTable::new(500, 20, 1.0);
        let mut q_dense = q_sparse.clone();
        let mut sparse = SparseTraces::default();
        let mut dense = DenseTraces::new(500 * 20);
        for episode in 0..20 {
            sparse.clear();
            dense.clear();
            for _ in 0..(30 + episode * 7) {
                // Revisit a small set often so traces accumulate above 1.
                let s = rng.random_range(0..40);
                let a = rng.random_range(0..20);
                let idx = q_sparse.index(s, a);
                sparse.accumulate(idx);
                dense.accumulate(idx);
                let ad = rng.random_range(-50.0..2.0) * 0.1;
                sparse.update_and_decay(&mut q_sparse, ad, 0.99 * 0.5);
                dense.update_and_decay(&mut q_dense, ad, 0.99 * 0.5);
            }
        }
        assert_eq!(q_sparse.values(), q_dense.values());
        assert!(q_sparse.values().iter().any(|&v| v != 1.0));
    }

    #[test]
    fn accumulating_traces_add_on_revisit() {
        let mut t = SparseTraces::default();
        t.accumulate(3);
        t.accumulate(3);
        assert_eq!(t.len(), 1);
        let mut q = QTable::new(1, 5, 0.0);
        t.update_and_decay(&mut q, 1.0, 0.5);
        assert_eq!(q.get(0, 3), 2.0);
        t.update_and_decay(&mut q, 1.0, 0.5);
        assert_eq!(q.get(0, 3), 3.0);
    }
}
