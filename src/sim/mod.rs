//! The differentiable articulated-body simulator (reduced coordinates, semi-implicit Euler,
//! ground penalty contact), after dflex as described in spec/shac-reference §3.

pub mod builder;
pub mod contact;
pub mod dynamics;
pub mod fluid;
pub mod integrate;
pub mod mass;
pub mod joint;
pub mod kinematics;
pub mod mjcf;
pub mod model;
pub mod muscle;
pub mod state;
pub mod step;
pub mod tendon;
pub mod mujoco_coords;
pub mod probe_dynamics;
