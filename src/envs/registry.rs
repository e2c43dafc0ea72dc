//! Every task by its name: what `shac train`, `shac eval` and `shac render` build from a run's
//! configuration. A task is a type of its own (CartPole, [`LocomotionEnv`], [`SnuHumanoid`]
//! with linear or Hill muscles), so the caller passes a [`TaskVisitor`], which is called with the
//! built task whatever its type.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::locomotion::env::LocomotionEnv;
use super::locomotion::Locomotion;
use super::scene::Scene;
use super::snu_humanoid::SnuHumanoid;
use super::CartPole;
use crate::sim::mass::{load_snu_dir, BodyFilter, BuiltinMass};
use crate::sim::model::Model;

/// The task names `build` knows, as the command line spells them.
pub const TASK_NAMES: &[&str] = &["cartpole", "hopper", "cheetah", "ant", "humanoid", "snu_humanoid"];

/// The tension model of the muscle humanoid's muscles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MuscleKind {
    /// T = α·0.36·f0, the reference's (`sim::muscle::LinearMuscle`).
    #[default]
    Linear,
    /// Hill-type force–length–velocity with a passive element (`sim::muscle::HillMuscle`).
    Hill,
}

/// Where the muscle humanoid's model comes from and how its muscles pull.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SnuOptions<'a> {
    /// A folder with the reference's MASS files (`human.xml`, `muscle284.xml`); None for the
    /// model shipped with the crate (`models/snu_lower*.xml`).
    pub assets: Option<&'a Path>,
    /// Keep every body of the reference skeleton instead of the lower body (spec §2.6).
    pub full_body: bool,
    /// Linear (reference) or Hill muscles.
    pub muscles: MuscleKind,
}

/// Something to do with a task, whatever its type.
pub trait TaskVisitor {
    /// What it returns.
    type Output;
    /// Does it with `task`.
    fn visit<K: Scene + 'static>(self, task: K) -> Self::Output;
}

/// Why a task could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// No task has this name.
    #[error("unknown task {0:?} (available: {names})", names = TASK_NAMES.join(", "))]
    Unknown(String),
    /// The task's model could not be loaded or prepared (the message names the file or part).
    #[error("task {task}: {reason}")]
    Build {
        /// The task's name.
        task: &'static str,
        /// What failed.
        reason: String,
    },
}

/// Builds the task named `env` as the reference runs it and hands it to `visitor`.
pub fn build<V: TaskVisitor>(env: &str, snu: &SnuOptions, visitor: V) -> Result<V::Output, TaskError> {
    if env == "cartpole" {
        return Ok(visitor.visit(CartPole));
    }
    if env == "snu_humanoid" {
        return build_snu(snu, visitor);
    }
    let task = Locomotion::from_name(env).ok_or_else(|| TaskError::Unknown(env.to_string()))?;
    let built = LocomotionEnv::new(task).map_err(|e| TaskError::Build { task: task.name(), reason: e.to_string() })?;
    Ok(visitor.visit(built))
}

fn build_snu<V: TaskVisitor>(snu: &SnuOptions, visitor: V) -> Result<V::Output, TaskError> {
    let fail = |reason: String| TaskError::Build { task: "snu_humanoid", reason };
    let model: Model = match snu.assets {
        Some(dir) => {
            let filter = if snu.full_body { BodyFilter::Full } else { BodyFilter::LowerBody };
            load_snu_dir(dir, filter).map_err(|e| fail(e.to_string()))?
        }
        None => BuiltinMass::SnuLower.load().map_err(|e| fail(e.to_string()))?,
    };
    Ok(match snu.muscles {
        MuscleKind::Linear => visitor.visit(SnuHumanoid::new(&model).map_err(|e| fail(e.to_string()))?),
        MuscleKind::Hill => visitor.visit(SnuHumanoid::with_hill(&model).map_err(|e| fail(e.to_string()))?),
    })
}
