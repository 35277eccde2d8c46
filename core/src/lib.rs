//! liftcell-core: the vocabulary every liftcell plugin shares.
//!
//! A liftcell *cell* is one robot hand, one camera, one food object at a time and one learner,
//! held in a bevy ECS world and advanced one 30 Hz control tick at a time through the ordered
//! [`schedule::CellSystems`] pipeline. This crate holds everything that does not depend on
//! which backend drives the hand: the scene schema ([`scene`]), the hand's joint and pad
//! vocabulary ([`hand`]), the tactile afferents ([`afferents`]), the grasp controller
//! ([`control`]), the LIFT learner and its baselines ([`learn`]), food types ([`food`]), the
//! cell itself ([`cell`]), recordings and their replay ([`record`], [`replay`]), and the
//! contract every backend keeps ([`backend`], [`schedule`], [`episode`]). Backends (the rapier
//! simulation, the real SDH) live in `plugins/` and depend on this crate, never the other way
//! round; core knows none of their settings. Studies, their metrics and what writes results
//! (CSV, JSON, plots, reports) are the `liftcell-study` crate's, not core's, so a food plugin
//! or a backend builds no plotting library.
//!
//! ```
//! use liftcell_core::learn::{Algorithm, GraspLearner, LearnerConfig};
//! use rand::SeedableRng;
//! let mut learner = GraspLearner::new(LearnerConfig::thesis_simulation(Algorithm::Lift));
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! // An untouched outer table ties everywhere: the middle action (15 N) is picked first.
//! let a0 = learner.begin_episode(&[126.0, 54.0], &mut rng);
//! assert!(a0.is_some());
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod afferents;
pub mod arm;
pub mod backend;
pub mod cell;
pub mod control;
pub mod episode;
pub mod error;
pub mod food;
pub mod hand;
pub mod kinematics;
pub mod learn;
pub mod limits;
pub mod record;
pub mod replay;
pub mod scene;
pub mod schedule;
pub mod vision;

pub use error::{SceneError, SceneIssue};
