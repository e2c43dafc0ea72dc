//! The differentiable articulated-body simulator: reduced coordinates, semi-implicit Euler,
//! ground penalty contact and muscles, after dflex (DiffRL's `dflex/sim.py` and its kernels);
//! its stages are named and ordered as MuJoCo's (`dynamics` module docs, `step` for a substep).

pub mod builder;
pub mod check;
pub mod contact;
pub mod dynamics;
pub mod fluid;
pub mod integrate;
pub mod mass_format;
pub mod joint;
pub mod kinematics;
pub mod mjcf;
pub mod model;
pub mod muscle;
pub mod path;
pub mod passive;
pub mod state;
pub mod step;
pub mod tendon;
pub mod mujoco_coords;
pub mod probe_dynamics;
