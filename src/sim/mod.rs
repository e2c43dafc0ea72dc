//! The differentiable articulated-body simulator (reduced coordinates, semi-implicit Euler,
//! ground penalty contact), after dflex as described in spec/shac-reference §3.

pub mod contact;
pub mod integrate;
pub mod joint;
pub mod model;
pub mod muscle;
pub mod mjcf;
pub mod builder;
pub mod dynamics;
pub mod kinematics;
pub mod state;
pub mod step;
