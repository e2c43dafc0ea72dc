//! The configuration files under `configs/`, embedded so that `shac train --env E --algo A`
//! works from any directory.

use super::config::Algo;

/// (task, variant, TOML text) for every shipped configuration.
pub const PRESETS: &[(&str, Algo, &str)] = &[
    ("cartpole", Algo::Shac, include_str!("../../configs/cartpole_shac.toml")),
    ("cartpole", Algo::ShacTd, include_str!("../../configs/cartpole_shac_td.toml")),
    ("cartpole", Algo::AobgTheo, include_str!("../../configs/cartpole_aobg_theo.toml")),
    ("cartpole", Algo::AobgEmp, include_str!("../../configs/cartpole_aobg_emp.toml")),
    ("cartpole", Algo::ZobgTheo, include_str!("../../configs/cartpole_zobg_theo.toml")),
    ("cartpole", Algo::ZobgEmp, include_str!("../../configs/cartpole_zobg_emp.toml")),
];

/// The shipped TOML for `env` × `algo`, if there is one.
pub fn preset(env: &str, algo: Algo) -> Option<&'static str> {
    PRESETS.iter().find(|(e, a, _)| *e == env && *a == algo).map(|p| p.2)
}
