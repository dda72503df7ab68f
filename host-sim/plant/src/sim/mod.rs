//! Physics of one quadruped on flat ground (rapier3d 0.36, impulse joints, 400 Hz).
//!
//! - [`urdf`]: a small URDF reader (primitive shapes, revolute/continuous/fixed joints);
//! - [`model`]: the URDF as rigid bodies (fixed links merged) and revolute joints;
//! - [`actuator`]: the motor model the plant applies (`ideal` or `dc-motor`);
//! - [`world`]: [`QuadrupedWorld`], the rapier world and its step/observe API.

pub mod actuator;
mod assembly;
pub mod body_pose;
mod contacts;
pub mod initial_state;
mod joint_math;
pub mod model;
mod placement;
pub mod settings;
pub mod urdf;
pub mod world;

pub use body_pose::BodyPose;
pub use contacts::TOUCH_DISTANCE;
pub use initial_state::{InitialState, NonFiniteInitialState};
pub use settings::{GroundContacts, PhysicsSettings, PHYSICS_DT, PHYSICS_STEPS_PER_CONTROL};
pub use world::{QuadrupedWorld, WorldError, OBSERVATION_LEN};
