//! `shac probe dynamics --model FILE.xml --state FILE.json`: the mass matrix, bias forces and
//! accelerations of a model at a state, in MuJoCo's coordinates, for comparison with `mj_fullM`,
//! `qfrc_bias` and `qacc`.
//!
//! The state file is one JSON object `{"qpos": [nq numbers], "qvel": [nv numbers]}` in MuJoCo's
//! ordering and frames (free joint: position, quaternion (w, x, y, z), linear velocity in the
//! world frame, angular velocity in the body frame; ball: quaternion, angular velocity in the
//! child frame). The answer is `{"mass_matrix": [nv][nv], "bias_forces": [nv], "qacc": [nv]}`
//! in the same coordinates: H with armature, c = Coriolis + centrifugal + gravity, and q̈ under
//! the joints' passive forces (springs, damping) with no actuation and no contact. Internally
//! the velocities are mapped to the simulator's (`sim::mujoco_coords`) and the results back.
//! Bad files or JSON are a [`DynamicsProbeError`]: the command prints it on stderr, exit code 2.

use std::path::Path;
use std::process::ExitCode;

use serde::{Deserialize, Serialize};

use super::dynamics::{acceleration_stage, position_stage, velocity_stage, DynamicsError, ForwardDynamics, MassMatrixMode};
use super::passive::passive_forces;
use super::mjcf::{load_file_for_dynamics, MjcfError};
use super::model::{JointType, Model};
use super::mujoco_coords::{dynamics_to_mujoco, velocity_from_mujoco};
use super::state::StateError;

/// Why the dynamics probe failed.
#[derive(Debug, thiserror::Error)]
pub enum DynamicsProbeError {
    /// A required option is missing.
    #[error("missing option --{0}")]
    MissingOption(&'static str),
    /// The model file could not be loaded (the error names the file, line and reason).
    #[error(transparent)]
    Model(#[from] MjcfError),
    /// The state file could not be read.
    #[error("{file}: {reason}")]
    StateFile {
        /// The path.
        file: String,
        /// Why.
        reason: String,
    },
    /// The state does not fit the model.
    #[error("{file}: {source}")]
    StateShape {
        /// The path.
        file: String,
        /// The mismatch.
        source: StateError,
    },
    /// A joint's quaternion in `qpos` is zero or not finite.
    #[error("{file}: qpos[{index}..{}] is joint `{joint}`'s quaternion and must be nonzero and finite", index + 4)]
    BadQuaternion {
        /// The path.
        file: String,
        /// The joint's name.
        joint: String,
        /// Its first coordinate in qpos.
        index: usize,
    },
    /// The dynamics failed (a non-finite result).
    #[error("dynamics: {0}")]
    Dynamics(#[from] DynamicsError),
    /// A result overflowed (JSON cannot carry ±∞).
    #[error("output `{0}` is not finite; the state is too large")]
    NonFiniteOutput(&'static str),
}

/// The state file's schema.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MujocoState {
    /// MuJoCo's qpos (nq).
    pub qpos: Vec<f64>,
    /// MuJoCo's qvel (nv).
    pub qvel: Vec<f64>,
}

/// The answer's schema.
#[derive(Debug, Serialize, PartialEq)]
pub struct DynamicsAnswer {
    /// H_mj, nv rows of nv.
    pub mass_matrix: Vec<Vec<f64>>,
    /// c_mj (nv).
    pub bias_forces: Vec<f64>,
    /// qacc (nv).
    pub qacc: Vec<f64>,
    /// `qfrc_passive` (nv): the passive forces in the solve.
    pub passive_forces: Vec<f64>,
}

/// The dynamics of `model` at a MuJoCo state (module docs). `file` names the state's source in
/// errors.
pub fn dynamics_at(model: &Model, state: &MujocoState, file: &str) -> Result<DynamicsAnswer, DynamicsProbeError> {
    let shape = |source| DynamicsProbeError::StateShape { file: file.to_string(), source };
    super::state::check_len("qpos", model.nq, state.qpos.len()).map_err(shape)?;
    super::state::check_len("qvel", model.nv, state.qvel.len()).map_err(shape)?;
    for link in &model.links {
        let j = &link.joint;
        let index = match j.kind {
            JointType::Free => j.q_start + 3,
            JointType::Ball => j.q_start,
            _ => continue,
        };
        let norm2: f64 = state.qpos[index..index + 4].iter().map(|x| x * x).sum();
        if !(norm2 > 0.0 && norm2.is_finite()) {
            return Err(DynamicsProbeError::BadQuaternion { file: file.to_string(), joint: j.name.clone(), index });
        }
    }
    let q = &state.qpos;
    let qd = velocity_from_mujoco(model, q, &state.qvel).map_err(shape)?;
    let mut data = ForwardDynamics::new(model);
    position_stage(model, q, &mut data)?;
    velocity_stage(model, &qd, &mut data)?;
    passive_forces(model, q, &qd, &mut data);
    acceleration_stage(model, &qd, MassMatrixMode::Refresh, &mut data)?;
    let mj = dynamics_to_mujoco(model, q, &qd, &data.qm, &data.qfrc_bias, &data.qacc, &data.qfrc_passive).map_err(shape)?;
    let finite = |name, v: &[f64]| if v.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(DynamicsProbeError::NonFiniteOutput(name)) };
    finite("mass_matrix", mj.mass_matrix.as_slice())?;
    finite("bias_forces", mj.bias_forces.as_slice())?;
    finite("qacc", mj.qacc.as_slice())?;
    finite("passive_forces", mj.passive_forces.as_slice())?;
    Ok(DynamicsAnswer {
        mass_matrix: mj.mass_matrix.row_iter().map(|r| r.iter().copied().collect()).collect(),
        bias_forces: mj.bias_forces.as_slice().to_vec(),
        qacc: mj.qacc.as_slice().to_vec(),
        passive_forces: mj.passive_forces.as_slice().to_vec(),
    })
}

/// Loads both files and returns the answer as JSON.
pub fn run(model: &Path, state: &Path) -> Result<String, DynamicsProbeError> {
    let m = load_file_for_dynamics(model)?;
    let file = state.display().to_string();
    let text = std::fs::read_to_string(state).map_err(|e| DynamicsProbeError::StateFile { file: file.clone(), reason: e.to_string() })?;
    let parsed: MujocoState = serde_json::from_str(&text).map_err(|e| DynamicsProbeError::StateFile { file: file.clone(), reason: e.to_string() })?;
    let answer = dynamics_at(&m, &parsed, &file)?;
    Ok(serde_json::to_string(&answer).expect("finite numbers serialise"))
}

/// The command: [`run`] → stdout; on error the message on stderr and exit code 2.
pub fn main(model: Option<&Path>, state: Option<&Path>) -> ExitCode {
    let result = (|| {
        let model = model.ok_or(DynamicsProbeError::MissingOption("model"))?;
        let state = state.ok_or(DynamicsProbeError::MissingOption("state"))?;
        run(model, state)
    })();
    match result {
        Ok(out) => {
            println!("{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("shac probe dynamics: {e}");
            ExitCode::from(2)
        }
    }
}
