//! The model files shipped with the crate (`models/*.xml`), embedded so that the library needs
//! no path at run time.

use super::{load_str, MjcfError};
use crate::sim::model::Model;

/// One of our own model files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BuiltinModel {
    /// `models/cartpole.xml`: slide cart (50 kg) and hinged pole (2.5 kg) (DiffRL's `envs/cartpole_swing_up.py`).
    Cartpole,
    /// `models/hopper.xml`: planar one-legged hopper, 15.82 kg (DiffRL's `envs/hopper.py`).
    Hopper,
    /// `models/half_cheetah.xml`: planar cheetah, 21.18 kg (DiffRL's `envs/cheetah.py`).
    HalfCheetah,
    /// `models/ant.xml`: free quadruped, 182.2 kg (DiffRL's `envs/ant.py`).
    Ant,
    /// `models/humanoid.xml`: free humanoid with 21 hinges, 40.84 kg (DiffRL's `envs/humanoid.py`).
    Humanoid,
}

impl BuiltinModel {
    /// Every built-in model.
    pub const ALL: [BuiltinModel; 5] = [
        BuiltinModel::Cartpole,
        BuiltinModel::Hopper,
        BuiltinModel::HalfCheetah,
        BuiltinModel::Ant,
        BuiltinModel::Humanoid,
    ];

    /// The file name under `models/`.
    pub fn file_name(self) -> &'static str {
        match self {
            BuiltinModel::Cartpole => "cartpole.xml",
            BuiltinModel::Hopper => "hopper.xml",
            BuiltinModel::HalfCheetah => "half_cheetah.xml",
            BuiltinModel::Ant => "ant.xml",
            BuiltinModel::Humanoid => "humanoid.xml",
        }
    }

    /// The MJCF text.
    pub fn xml(self) -> &'static str {
        match self {
            BuiltinModel::Cartpole => include_str!("../../../models/cartpole.xml"),
            BuiltinModel::Hopper => include_str!("../../../models/hopper.xml"),
            BuiltinModel::HalfCheetah => include_str!("../../../models/half_cheetah.xml"),
            BuiltinModel::Ant => include_str!("../../../models/ant.xml"),
            BuiltinModel::Humanoid => include_str!("../../../models/humanoid.xml"),
        }
    }

    /// The loaded model (errors, which the tests rule out, name `models/<file>`).
    pub fn load(self) -> Result<Model, MjcfError> {
        load_str(self.xml(), &format!("models/{}", self.file_name()))
    }
}
