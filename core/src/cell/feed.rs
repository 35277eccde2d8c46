//! The food feed: which type and object each episode gets.

use crate::food::FoodSample;
use crate::learn::LearnerConfig;
use crate::scene::{FeedOrder, FeedType};
use bevy_ecs::prelude::*;

/// The food feed: the resolved types, how the next is picked, and an optional fixed object
/// (min-force runs: type index and scale).
#[derive(Resource, Clone, Debug)]
pub struct FoodFeed {
    /// The types, in scene order.
    pub types: Vec<FeedType>,
    /// How the next type is picked.
    pub order: FeedOrder,
    /// Use this type and scale instead of drawing.
    pub fixed: Option<(usize, f64)>,
}

impl FoodFeed {
    /// The scene's feed.
    pub fn new(types: Vec<FeedType>, order: FeedOrder) -> Self {
        Self { types, order, fixed: None }
    }

    /// Always type `index` at scale `scale`.
    pub fn fixed(types: Vec<FeedType>, index: usize, scale: f64) -> Self {
        Self { types, order: FeedOrder::Cycle, fixed: Some((index, scale)) }
    }

    /// The learner configuration of type `index`.
    pub fn learner(&self, index: usize) -> &LearnerConfig {
        &self.types[index.min(self.types.len() - 1)].learner
    }

    /// Type `index`.
    pub fn get(&self, index: usize) -> &FeedType {
        &self.types[index.min(self.types.len() - 1)]
    }

    /// Draws the next object. A single-type feed draws nothing for the type, so its random
    /// stream is that of the object alone.
    pub fn draw(&self, episode: usize, rng: &mut dyn rand::RngCore) -> FoodSample {
        if let Some((i, s)) = self.fixed {
            let mut sample = FoodSample::at_scale(&self.get(i).spec, s);
            sample.type_index = i;
            return sample;
        }
        let index = match (self.types.len(), self.order) {
            (1, _) => 0,
            (n, FeedOrder::Cycle) => episode % n,
            (n, FeedOrder::Random) => {
                use rand::Rng;
                let total: f64 = self.types.iter().map(|t| t.weight).sum();
                let mut x = rng.random::<f64>() * total;
                self.types
                    .iter()
                    .position(|t| {
                        x -= t.weight;
                        x < 0.0
                    })
                    .unwrap_or(n - 1)
            }
        };
        let t = &self.types[index];
        let mut sample = t.food.sample(&t.spec, rng);
        sample.type_index = index;
        sample
    }
}
