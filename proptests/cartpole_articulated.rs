//! CartPole's closed-form 2-DoF dynamics (`envs::cartpole`) agree with the articulated-body
//! simulator (`sim::step`) running our `models/cartpole.xml` with the same parameters: the
//! reference's always-on limit damping (1.0 on both dofs), cart limits ±4 m with limit_ke 100,
//! armature 0.01, 4 substeps of 1/240 s, the mass matrix formed once per control step.
//!
//! Tolerance: the two compute the same real numbers by different operation orders (2×2 closed
//! form versus CRBA, RNEA and a tree Cholesky); over 4 substeps the rounding stays at a few
//! hundred ε of the state's magnitude (≲ 10), so 1e-9 absolute, the bound, has a wide
//! margin and is six orders below any modelling difference (a missing armature changes the
//! state by ~1e-4 in one step).

use proptest::prelude::*;
use shac::envs::cartpole::{CartPole, ARMATURE, CART_LIMIT, DAMPING, DT, LIMIT_KE, SUBSTEPS};
use shac::envs::Task;
use shac::sim::mjcf::BuiltinModel;
use shac::sim::model::Model;
use shac::sim::state::State;
use shac::sim::step::{Inputs, Simulator, StepConfig, StepWorkspace};
use shac_oracles::strategies::float_in;

fn articulated_cartpole() -> Simulator {
    let mut model: Model = BuiltinModel::Cartpole.load().expect("built-in model loads");
    for link in &mut model.links {
        let j = &mut link.joint;
        if j.kind == shac::sim::model::JointType::Fixed {
            continue;
        }
        assert_eq!(j.armature, ARMATURE);
        j.damping = DAMPING;
        j.limit_ke = LIMIT_KE;
        j.limit_kd = 0.0;
    }
    let cart = model.joint_by_name("cart").unwrap();
    assert_eq!(model.links[cart].joint.range, Some((-CART_LIMIT, CART_LIMIT)));
    let config = StepConfig { dt: DT, substeps: SUBSTEPS, mass_matrix_every: SUBSTEPS, ground: false };
    Simulator::new(&model, config).expect("valid step config")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn closed_form_matches_articulated_simulator(
        x in float_in(-4.5, 4.5), theta in float_in(-7.0, 7.0),
        xd in float_in(-3.0, 3.0), thetad in float_in(-8.0, 8.0),
        a in float_in(-1.0, 1.0),
    ) {
        let sim = articulated_cartpole();
        let closed = CartPole.dynamics::<f64>(&[x, theta, xd, thetad], &[a]);
        let mut work = StepWorkspace::new(sim.model());
        let state = State { q: vec![x, theta], qd: vec![xd, thetad] };
        let inputs = Inputs { ctrl: vec![a], activations: vec![] };
        let next = sim.control_step(&state, &inputs, &mut work).unwrap();
        let articulated = [next.q[0], next.q[1], next.qd[0], next.qd[1]];
        for i in 0..4 {
            prop_assert!((closed[i] - articulated[i]).abs() <= 1e-9,
                "state {i}: closed form {} vs articulated {}", closed[i], articulated[i]);
        }
    }
}
