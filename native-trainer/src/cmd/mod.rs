//! One module per subcommand.

pub mod energy;
pub mod policies;
pub mod simulate;
