//! The paper's baselines: the IDM-driven ego and GBTPA, with the rule-based lane change
//! they share.

pub mod graph;
pub mod idm;
pub mod lane_rule;

pub use graph::GraphPolicy;
pub use idm::IdmPolicy;
pub use lane_rule::LaneChangeRule;
