//! The policy network (feature `nn`): the paper's multi-stream Dueling DQN in candle, its
//! presets, the im2col convolution, weights as safetensors bytes with a JSON manifest, and
//! the hybrid agent built from them ([`Weights::agent`]).
//! It lives in core so the trainer, the evaluation and the wasm page run the same code.

pub mod agent;
pub mod batch;
pub mod blocks;
pub mod config;
pub mod conv;
pub mod kernel;
pub mod model;
pub mod weights;

pub use agent::{BatchNetworkSource, NetworkSource};
pub use batch::BatchNet;
pub use config::{NetConfig, Preset};
pub use model::QNetwork;
pub use weights::{Manifest, Weights};
