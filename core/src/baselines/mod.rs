//! The paper's baselines: the IDM-driven ego and (later) GBTPA, with the rule-based lane
//! change they share.

pub mod idm;
pub mod lane_rule;

pub use idm::IdmPolicy;
pub use lane_rule::LaneChangeRule;
