//! One module per subcommand.

pub mod energy;
pub mod eval;
pub mod policies;
pub mod simulate;
