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
use crate::sim::mass_format::{load_snu_dir, BodyFilter, BuiltinMass};
use crate::sim::model::Model;

/// A task, whatever its name: the one place the tasks are listed ([`TASKS`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskKind {
    /// CartPole swing-up.
    CartPole,
    /// Hopper, Cheetah, Ant or Humanoid.
    Locomotion(Locomotion),
    /// The muscle-actuated humanoid.
    SnuHumanoid,
}

/// Every task by the name the command line and the configurations spell.
pub const TASKS: [(&str, TaskKind); 6] = [
    ("cartpole", TaskKind::CartPole),
    ("hopper", TaskKind::Locomotion(Locomotion::Hopper)),
    ("cheetah", TaskKind::Locomotion(Locomotion::Cheetah)),
    ("ant", TaskKind::Locomotion(Locomotion::Ant)),
    ("humanoid", TaskKind::Locomotion(Locomotion::Humanoid)),
    ("snu_humanoid", TaskKind::SnuHumanoid),
];

/// The task names `build` knows, in [`TASKS`]' order.
pub const TASK_NAMES: &[&str] = &{
    let mut names = [""; TASKS.len()];
    let mut i = 0;
    while i < TASKS.len() {
        names[i] = TASKS[i].0;
        i += 1;
    }
    names
};

impl TaskKind {
    /// The task named `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        TASKS.iter().find(|(n, _)| *n == name).map(|&(_, kind)| kind)
    }

    /// Its name in [`TASKS`].
    pub fn name(self) -> &'static str {
        TASKS.iter().find(|(_, kind)| *kind == self).map(|&(n, _)| n).expect("every task kind is listed in TASKS")
    }
}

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
    /// Keep every body of the reference skeleton instead of the lower body (the reference keeps
    /// the 11 bodies below the waist, [`crate::sim::mass_format::LOWER_BODY`]).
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

#[cfg(test)]
mod tests {
    use super::{TaskKind, TASKS, TASK_NAMES};

    /// Each name is listed once, and names and kinds map to each other both ways.
    #[test]
    fn names_and_kinds_round_trip() {
        for (i, &(name, kind)) in TASKS.iter().enumerate() {
            assert_eq!(TASK_NAMES[i], name);
            assert_eq!(TaskKind::from_name(name), Some(kind));
            assert_eq!(kind.name(), name);
            assert!(TASKS[..i].iter().all(|&(n, k)| n != name && k != kind), "{name} listed twice");
        }
        assert_eq!(TaskKind::from_name("walker"), None);
    }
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
    match TaskKind::from_name(env).ok_or_else(|| TaskError::Unknown(env.to_string()))? {
        TaskKind::CartPole => Ok(visitor.visit(CartPole)),
        TaskKind::SnuHumanoid => build_snu(snu, visitor),
        TaskKind::Locomotion(task) => {
            let built = LocomotionEnv::new(task).map_err(|e| TaskError::Build { task: task.name(), reason: e.to_string() })?;
            Ok(visitor.visit(built))
        }
    }
}

fn build_snu<V: TaskVisitor>(snu: &SnuOptions, visitor: V) -> Result<V::Output, TaskError> {
    let fail = |reason: String| TaskError::Build { task: TaskKind::SnuHumanoid.name(), reason };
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
