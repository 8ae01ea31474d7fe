//! The paper's baselines: the IDM-driven ego and GBTPA, with the rule-based lane change
//! they share; and the full-knowledge bound beside them, the oracle.

pub mod graph;
pub mod idm;
pub mod lane_rule;
pub mod oracle;

pub use graph::GraphPolicy;
pub use idm::IdmPolicy;
pub use lane_rule::LaneChangeRule;
pub use oracle::OraclePolicy;
