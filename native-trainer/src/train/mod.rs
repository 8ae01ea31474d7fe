//! The candle trainer: Dueling (Double) DQN with prioritized replay on the camera + LSTM
//! network of `ecodrive_core::network` (docs/training.md).

pub mod adam;
pub mod bytes;
pub mod candle;
pub mod checkpoint;
pub mod config;
pub mod fast;
pub mod learner;
pub mod recipe;
pub mod replay;
pub mod run;
pub mod sumtree;
#[cfg(test)]
mod tests;

pub use config::TrainConfig;
pub use run::{Journey, RULES, Trainer};
