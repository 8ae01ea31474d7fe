//! One module per subcommand.

pub mod bench;
pub mod camera;
pub mod combine;
pub mod energy;
pub mod eval;
pub mod export;
pub mod front;
pub mod policies;
pub mod qvalues;
pub mod simulate;
pub mod train;
