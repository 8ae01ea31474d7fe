//! The ego vehicle's models: its energy use and its sensors.

pub mod energy;
pub mod sensors;
