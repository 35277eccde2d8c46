//! A small (μ/μ_w, λ)-CMA-ES with an ask/tell interface, one candidate per episode (thesis
//! future work: a black-box optimiser for the outer loop).
//!
//! The update is the standard one of Hansen's tutorial ("The CMA Evolution Strategy", 2016):
//! weighted recombination of the best μ of λ candidates, cumulative step-size adaptation, and
//! rank-one plus rank-μ covariance updates. The crate `cmaes` runs its own objective loop
//! (and pulls a second nalgebra and rand); a learner needs one candidate per episode, so this
//! module keeps the state between calls and draws from the roll-out's generator.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The optimiser's state (plain vectors, so it serialises with the learner).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CmaEs {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    mean: Vec<f64>,
    sigma: f64,
    /// Covariance, row-major n × n.
    cov: Vec<f64>,
    pc: Vec<f64>,
    ps: Vec<f64>,
    /// The current generation's candidates (in z and x space) and their fitness.
    zs: Vec<Vec<f64>>,
    xs: Vec<Vec<f64>>,
    fitness: Vec<f64>,
    /// Generations completed.
    pub generations: usize,
}

impl CmaEs {
    /// Starting at `mean` with step size `sigma`, default population size.
    pub fn new(mean: Vec<f64>, sigma: f64) -> Self {
        let n = mean.len().max(1);
        let nf = n as f64;
        let lambda = 4 + (3.0 * nf.ln()).floor() as usize;
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu).map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln()).collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (0.0f64).max(((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let mut cov = vec![0.0; n * n];
        (0..n).for_each(|i| cov[i * n + i] = 1.0);
        Self {
            n,
            lambda,
            mu,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            mean,
            sigma,
            cov,
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            zs: Vec::new(),
            xs: Vec::new(),
            fitness: Vec::new(),
            generations: 0,
        }
    }

    /// Population size λ.
    pub fn lambda(&self) -> usize {
        self.lambda
    }

    /// The current mean (the best guess).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    fn eigen(&self) -> (DMatrix<f64>, DVector<f64>) {
        let c = DMatrix::from_row_slice(self.n, self.n, &self.cov);
        let e = SymmetricEigen::new(c);
        let d = e.eigenvalues.map(|v| v.max(1e-20).sqrt());
        (e.eigenvectors, d)
    }

    /// The next candidate to evaluate: `x = m + σ·B·D·z`, `z ~ N(0, I)`.
    pub fn ask(&mut self, rng: &mut impl Rng) -> Vec<f64> {
        let (b, d) = self.eigen();
        let z = DVector::from_iterator(self.n, (0..self.n).map(|_| standard_normal(rng)));
        let y = &b * d.component_mul(&z);
        let x: Vec<f64> = (0..self.n).map(|i| self.mean[i] + self.sigma * y[i]).collect();
        self.zs.push(z.iter().copied().collect());
        self.xs.push(x.clone());
        x
    }

    /// Withdraws the last candidate asked for if it was never evaluated (an episode that
    /// ended before it could be judged).
    pub fn retract(&mut self) {
        if self.xs.len() > self.fitness.len() {
            self.xs.pop();
            self.zs.pop();
        }
    }

    /// The fitness (higher is better) of the last candidate asked for. After λ of them the
    /// distribution is updated.
    pub fn tell(&mut self, fitness: f64) {
        if self.fitness.len() >= self.xs.len() {
            return; // No candidate outstanding.
        }
        self.fitness.push(if fitness.is_finite() { fitness } else { f64::NEG_INFINITY });
        if self.fitness.len() < self.lambda {
            return;
        }
        let n = self.n;
        let mut order: Vec<usize> = (0..self.lambda).collect();
        order.sort_by(|&a, &b| self.fitness[b].total_cmp(&self.fitness[a]));
        let old = DVector::from_vec(self.mean.clone());
        let xs: Vec<DVector<f64>> = order.iter().take(self.mu).map(|&i| DVector::from_vec(self.xs[i].clone())).collect();
        let zs: Vec<DVector<f64>> = order.iter().take(self.mu).map(|&i| DVector::from_vec(self.zs[i].clone())).collect();
        let mean = xs.iter().zip(&self.weights).fold(DVector::zeros(n), |acc, (x, w)| acc + x * *w);
        let zmean = zs.iter().zip(&self.weights).fold(DVector::zeros(n), |acc, (z, w)| acc + z * *w);
        let (b, _) = self.eigen();
        let ps = DVector::from_vec(self.ps.clone()) * (1.0 - self.cs) + &b * zmean * (self.cs * (2.0 - self.cs) * self.mueff).sqrt();
        let generation = (self.generations + 1) as f64;
        let hsig = ps.norm() / (1.0 - (1.0 - self.cs).powf(2.0 * generation)).sqrt() / self.chi_n < 1.4 + 2.0 / (n as f64 + 1.0);
        let step = (&mean - &old) / self.sigma;
        let pc = DVector::from_vec(self.pc.clone()) * (1.0 - self.cc) + &step * (if hsig { (self.cc * (2.0 - self.cc) * self.mueff).sqrt() } else { 0.0 });
        let mut c = DMatrix::from_row_slice(n, n, &self.cov);
        let rank_one = &pc * pc.transpose();
        let rank_mu = xs.iter().zip(&self.weights).fold(DMatrix::zeros(n, n), |acc, (x, w)| {
            let y = (x - &old) / self.sigma;
            acc + &y * y.transpose() * *w
        });
        let correction = if hsig { 0.0 } else { self.cc * (2.0 - self.cc) };
        c = c * (1.0 - self.c1 - self.cmu + self.c1 * correction) + rank_one * self.c1 + rank_mu * self.cmu;
        // Keep it symmetric.
        let c = (&c + c.transpose()) * 0.5;
        self.sigma *= ((self.cs / self.damps) * (ps.norm() / self.chi_n - 1.0)).exp();
        self.sigma = self.sigma.clamp(1e-8, 1e8);
        self.mean = mean.iter().copied().collect();
        self.ps = ps.iter().copied().collect();
        self.pc = pc.iter().copied().collect();
        self.cov = (0..n * n).map(|k| c[(k / n, k % n)]).collect();
        self.zs.clear();
        self.xs.clear();
        self.fitness.clear();
        self.generations += 1;
    }
}

/// A standard normal draw (Box–Muller).
fn standard_normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn it_finds_the_optimum_of_a_shifted_quadratic() {
        let mut es = CmaEs::new(vec![0.0, 0.0, 0.0], 0.5);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let target = [1.0, -2.0, 0.5];
        for _ in 0..200 * es.lambda() {
            let x = es.ask(&mut rng);
            let f = -x.iter().zip(target).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
            es.tell(f);
        }
        for (m, t) in es.mean().iter().zip(target) {
            assert!((m - t).abs() < 1e-3, "{:?}", es.mean());
        }
    }

    #[test]
    fn a_noisy_episode_fitness_still_moves_the_mean_the_right_way() {
        // One noisy evaluation per candidate, as one episode gives.
        let mut es = CmaEs::new(vec![0.0], 1.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..300 {
            let x = es.ask(&mut rng);
            let noise: f64 = rng.random::<f64>() - 0.5;
            es.tell(-(x[0] - 3.0).abs() + 0.3 * noise);
        }
        assert!((es.mean()[0] - 3.0).abs() < 0.5, "{:?}", es.mean());
    }
}
