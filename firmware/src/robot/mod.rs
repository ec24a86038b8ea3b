//! Robot kinematics (paper Sec. III, eq. 7): a serial chain of revolute and prismatic
//! joints, its forward kinematics and geometric Jacobian, and the default arm — a Comau
//! Smart-Six on a linear track (docs/design.md §5).

mod chain;
mod config;
mod ik;
mod limits;
mod redundancy;
mod smart_six;

pub use chain::{Chain, Joint, JointKind};
pub use config::RobotConfig;
pub use ik::{REACH_AXIS_TOLERANCE_RAD, REACH_POSITION_TOLERANCE_M, Reach, ReachStatus, reach};
pub use limits::JointLimits;
pub use redundancy::{
    DAMPING_THRESHOLD, MAX_DAMPING, NullSpaceCost, joint_velocities, joint_velocities_within,
};
pub use smart_six::{HOME, home, smart_six_arm, smart_six_on_track};
