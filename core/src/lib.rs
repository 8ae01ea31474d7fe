//! ecodrive-core: a deterministic simulator of one signalized approach with mixed traffic,
//! the ego's sensors and energy model, and everything that drives the ego.
//!
//! Layers follow the folder tree: [`world`] (road, signal, traffic, integration), [`ego`]
//! (sensors, energy), [`policy`] (the driver interface), [`baselines`] (IDM, GBTPA),
//! [`scenario`] (the paper's test grid) and [`digest`] (bit-exact fingerprints used by the
//! determinism tests). No platform code lives here: the same seed
//! gives the same bits natively and in wasm.

pub mod agent;
pub mod baselines;
pub mod camera;
pub mod config;
pub mod digest;
pub mod ego;
pub mod error;
#[cfg(feature = "nn")]
pub mod network;
pub mod policy;
pub mod scenario;
pub mod world;

pub use config::WorldConfig;
pub use error::{Error, Result};
pub use policy::Policy;
pub use scenario::Scenario;
pub use world::World;
