//! The configuration files under `configs/`, embedded so that `shac train --env E --algo A`
//! works from any directory.

use super::config::Algo;

/// (task, variant, TOML text) for every shipped configuration.
pub const PRESETS: &[(&str, Algo, &str)] = &[
    ("cartpole", Algo::Shac, include_str!("../../configs/cartpole_shac.toml")),
    ("cartpole", Algo::ShacTd, include_str!("../../configs/cartpole_shac_td.toml")),
    ("cartpole", Algo::ShacTdSeed, include_str!("../../configs/cartpole_shac_td_seed.toml")),
    ("cartpole", Algo::AobgTheo, include_str!("../../configs/cartpole_aobg_theo.toml")),
    ("cartpole", Algo::AobgEmp, include_str!("../../configs/cartpole_aobg_emp.toml")),
    ("cartpole", Algo::ZobgTheo, include_str!("../../configs/cartpole_zobg_theo.toml")),
    ("cartpole", Algo::ZobgEmp, include_str!("../../configs/cartpole_zobg_emp.toml")),
    ("hopper", Algo::Shac, include_str!("../../configs/hopper_shac.toml")),
    ("hopper", Algo::ShacTd, include_str!("../../configs/hopper_shac_td.toml")),
    ("hopper", Algo::ShacTdSeed, include_str!("../../configs/hopper_shac_td_seed.toml")),
    ("hopper", Algo::AobgTheo, include_str!("../../configs/hopper_aobg_theo.toml")),
    ("hopper", Algo::AobgEmp, include_str!("../../configs/hopper_aobg_emp.toml")),
    ("hopper", Algo::ZobgTheo, include_str!("../../configs/hopper_zobg_theo.toml")),
    ("hopper", Algo::ZobgEmp, include_str!("../../configs/hopper_zobg_emp.toml")),
    ("cheetah", Algo::Shac, include_str!("../../configs/cheetah_shac.toml")),
    ("cheetah", Algo::ShacTd, include_str!("../../configs/cheetah_shac_td.toml")),
    ("cheetah", Algo::ShacTdSeed, include_str!("../../configs/cheetah_shac_td_seed.toml")),
    ("cheetah", Algo::AobgTheo, include_str!("../../configs/cheetah_aobg_theo.toml")),
    ("cheetah", Algo::AobgEmp, include_str!("../../configs/cheetah_aobg_emp.toml")),
    ("cheetah", Algo::ZobgTheo, include_str!("../../configs/cheetah_zobg_theo.toml")),
    ("cheetah", Algo::ZobgEmp, include_str!("../../configs/cheetah_zobg_emp.toml")),
    ("ant", Algo::Shac, include_str!("../../configs/ant_shac.toml")),
    ("ant", Algo::ShacTd, include_str!("../../configs/ant_shac_td.toml")),
    ("ant", Algo::ShacTdSeed, include_str!("../../configs/ant_shac_td_seed.toml")),
    ("ant", Algo::AobgTheo, include_str!("../../configs/ant_aobg_theo.toml")),
    ("ant", Algo::AobgEmp, include_str!("../../configs/ant_aobg_emp.toml")),
    ("ant", Algo::ZobgTheo, include_str!("../../configs/ant_zobg_theo.toml")),
    ("ant", Algo::ZobgEmp, include_str!("../../configs/ant_zobg_emp.toml")),
    ("humanoid", Algo::Shac, include_str!("../../configs/humanoid_shac.toml")),
    ("humanoid", Algo::ShacTd, include_str!("../../configs/humanoid_shac_td.toml")),
    ("humanoid", Algo::ShacTdSeed, include_str!("../../configs/humanoid_shac_td_seed.toml")),
    ("humanoid", Algo::AobgTheo, include_str!("../../configs/humanoid_aobg_theo.toml")),
    ("humanoid", Algo::AobgEmp, include_str!("../../configs/humanoid_aobg_emp.toml")),
    ("humanoid", Algo::ZobgTheo, include_str!("../../configs/humanoid_zobg_theo.toml")),
    ("humanoid", Algo::ZobgEmp, include_str!("../../configs/humanoid_zobg_emp.toml")),
    ("snu_humanoid", Algo::Shac, include_str!("../../configs/snu_humanoid_shac.toml")),
    ("snu_humanoid", Algo::ShacTd, include_str!("../../configs/snu_humanoid_shac_td.toml")),
    ("snu_humanoid", Algo::ShacTdSeed, include_str!("../../configs/snu_humanoid_shac_td_seed.toml")),
];

/// The shipped TOML for `env` × `algo`, if there is one.
pub fn preset(env: &str, algo: Algo) -> Option<&'static str> {
    PRESETS.iter().find(|(e, a, _)| *e == env && *a == algo).map(|p| p.2)
}
