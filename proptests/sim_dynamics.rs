//! The simulator's differentiable core on random articulated trees: forward kinematics, body
//! velocities, bias forces, the mass matrix and q̈(q, q̇, τ, f_ext), each against its adjoint
//! by the dot-product test (both oracles); and the physics they must obey: H symmetric positive
//! definite, ½q̇ᵀHq̇ = kinetic energy, twists = d/dt of the poses, bias at rest = ∇ potential,
//! momentum conservation of a floating tree.

use nalgebra::{DMatrix, DVector, RealField, Vector3};
use num_dual::Dual64;
use proptest::prelude::*;
use shac::sim::builder::{random_state, random_tree, random_tree_with, RandomTree};
use shac::sim::dynamics::{
    acceleration_stage_vjp, crb, crb_vjp, forward_dynamics, forward_dynamics_vjp, position_stage, position_stage_vjp, rne,
    rne_vjp, velocity_stage, velocity_stage_vjp, ForwardDynamics, ForwardDynamicsBar, MassMatrixMode,
};
use shac::sim::kinematics::{body_velocities, body_velocities_vjp, forward_kinematics, forward_kinematics_vjp, Kinematics, KinematicsBar};
use shac::sim::model::{JointType, Model};
use shac::spatial::{Force, Motion};
use shac_oracles::check::{dot_product_test, standard_normal_vec, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::seed;
use shac_oracles::GenericFunction;

use super::spatial::{inertia, push_inertia, push_transform, transform};

/// Which stage is under test, and its flattened inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Stage {
    /// q ↦ (poses (12 per link), S (6 per dof), I (13 per link)).
    Kinematics,
    /// (q, q̇) ↦ twists (6 per link).
    Velocities,
    /// (q, q̇, f_ext) ↦ c.
    Bias,
    /// q ↦ H's lower triangle.
    MassMatrix,
    /// (q, q̇, τ, f_ext) ↦ (q̈, link poses, link twists): the three stages, with the poses and
    /// twists as further outputs, as contact and observations consume them.
    Acceleration,
    /// (q₀, q, q̇, τ) ↦ q̈ with H and its factor formed at q₀ (the cached mass matrix).
    CachedAcceleration,
}

struct StageFn {
    model: Model,
    stage: Stage,
}

fn tri(n: usize) -> usize {
    n * (n + 1) / 2
}

impl StageFn {
    fn sizes(&self) -> (usize, usize, usize) {
        (self.model.nq, self.model.nv, self.model.links.len())
    }
}

fn forces<T: RealField + Copy>(x: &[T], n: usize) -> Vec<Force<T>> {
    (0..n).map(|i| Force::from_slice(&x[6 * i..6 * i + 6])).collect()
}

/// The position, velocity and RNEA stages at (q, q̇) with external wrenches `f_ext`.
fn bias_at<T: RealField + Copy>(m: &Model, q: &[T], qd: &[T], f_ext: &[Force<T>]) -> ForwardDynamics<T> {
    let mut d = ForwardDynamics::new(m);
    position_stage(m, q, &mut d).unwrap();
    velocity_stage(m, qd, &mut d).unwrap();
    d.cfrc_ext.copy_from_slice(f_ext);
    rne(m, qd, &mut d);
    d
}

impl GenericFunction for StageFn {
    fn input_dim(&self) -> usize {
        let (nq, nv, nl) = self.sizes();
        match self.stage {
            Stage::Kinematics | Stage::MassMatrix => nq,
            Stage::Velocities => nq + nv,
            Stage::Bias => nq + nv + 6 * nl,
            Stage::Acceleration => nq + 2 * nv + 6 * nl,
            Stage::CachedAcceleration => 2 * nq + 2 * nv,
        }
    }
    fn output_dim(&self) -> usize {
        let (_, nv, nl) = self.sizes();
        match self.stage {
            Stage::Kinematics => 25 * nl + 6 * nv,
            Stage::Velocities => 6 * nl,
            Stage::Acceleration => nv + 18 * nl,
            Stage::Bias | Stage::CachedAcceleration => nv,
            Stage::MassMatrix => tri(nv),
        }
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let m = &self.model;
        let (nq, nv, nl) = self.sizes();
        let mut kin = Kinematics::new(m);
        let mut out = Vec::new();
        match self.stage {
            Stage::Kinematics => {
                forward_kinematics(m, x, &mut kin).unwrap();
                kin.pose.iter().for_each(|p| push_transform(&mut out, p));
                kin.subspace.iter().for_each(|s| out.extend(s.to_array()));
                kin.inertia.iter().for_each(|i| push_inertia(&mut out, i));
            }
            Stage::Velocities => {
                forward_kinematics(m, &x[..nq], &mut kin).unwrap();
                let mut v = vec![Motion::zero(); nl];
                body_velocities(m, &kin, &x[nq..], &mut v).unwrap();
                v.iter().for_each(|v| out.extend(v.to_array()));
            }
            Stage::Bias => {
                let d = bias_at(m, &x[..nq], &x[nq..nq + nv], &forces(&x[nq + nv..], nl));
                out = d.qfrc_bias;
            }
            Stage::MassMatrix => {
                let mut d = ForwardDynamics::new(m);
                position_stage(m, x, &mut d).unwrap();
                crb(m, &mut d);
                let h = &d.qm;
                out = (0..nv).flat_map(|i| (0..=i).map(move |j| (i, j))).map(|(i, j)| h[i * nv + j]).collect();
            }
            Stage::Acceleration => {
                let mut d = ForwardDynamics::new(m);
                let (q, rest) = x.split_at(nq);
                let (qd, rest) = rest.split_at(nv);
                let (tau, fe) = rest.split_at(nv);
                forward_dynamics(m, q, qd, tau, &forces(fe, nl), MassMatrixMode::Refresh, &mut d).unwrap();
                out = d.qacc.clone();
                d.kinematics.pose.iter().for_each(|p| push_transform(&mut out, p));
                d.cvel.iter().for_each(|v| out.extend(v.to_array()));
            }
            Stage::CachedAcceleration => {
                let mut d = ForwardDynamics::new(m);
                let (q0, rest) = x.split_at(nq);
                let (q, rest) = rest.split_at(nq);
                let (qd, tau) = rest.split_at(nv);
                let zero = vec![T::zero(); nv];
                forward_dynamics(m, q0, &zero, &zero, &[], MassMatrixMode::Refresh, &mut d).unwrap();
                forward_dynamics(m, q, qd, tau, &[], MassMatrixMode::Cached, &mut d).unwrap();
                out = d.qacc;
            }
        }
        out
    }
}

/// The adjoint of each stage, composed from the library's VJPs.
fn stage_vjp(f: &StageFn, x: &[f64], yb: &[f64]) -> Vec<f64> {
    let m = &f.model;
    let (nq, nv, nl) = f.sizes();
    let mut kin = Kinematics::new(m);
    let mut kb = KinematicsBar::new(m);
    let mut out = vec![0.0; x.len()];
    match f.stage {
        Stage::Kinematics => {
            forward_kinematics(m, x, &mut kin).unwrap();
            for i in 0..nl {
                kb.pose[i] = transform(&yb[12 * i..]);
                kb.inertia[i] = inertia(&yb[12 * nl + 6 * nv + 13 * i..]);
            }
            for k in 0..nv {
                kb.subspace[k] = Motion::from_slice(&yb[12 * nl + 6 * k..]);
            }
            forward_kinematics_vjp(m, x, &kin, &mut kb, &mut out).unwrap();
            let zero = KinematicsBar::new(m);
            assert!(kb.pose == zero.pose && kb.subspace == zero.subspace && kb.inertia == zero.inertia, "forward_kinematics_vjp must leave its cotangents zero");
        }
        Stage::Velocities => {
            let (q, qd) = x.split_at(nq);
            forward_kinematics(m, q, &mut kin).unwrap();
            let mut vb: Vec<Motion<f64>> = (0..nl).map(|i| Motion::from_slice(&yb[6 * i..])).collect();
            let (oq, oqd) = out.split_at_mut(nq);
            body_velocities_vjp(m, &kin, qd, &mut vb, &mut kb.subspace, oqd).unwrap();
            forward_kinematics_vjp(m, q, &kin, &mut kb, oq).unwrap();
        }
        Stage::Bias => {
            let (q, rest) = x.split_at(nq);
            let (qd, fe) = rest.split_at(nv);
            let d = bias_at(m, q, qd, &forces(fe, nl));
            let mut bar = ForwardDynamicsBar::new(m);
            bar.qfrc_bias.copy_from_slice(yb);
            rne_vjp(m, qd, &d, &mut bar);
            velocity_stage_vjp(m, qd, &d, &mut bar).unwrap();
            position_stage_vjp(m, q, &d, &mut bar).unwrap();
            out[..nq].copy_from_slice(&bar.q);
            out[nq..nq + nv].copy_from_slice(&bar.qd);
            for i in 0..nl {
                out[nq + nv + 6 * i..nq + nv + 6 * i + 6].copy_from_slice(&bar.cfrc_ext[i].to_array());
            }
        }
        Stage::MassMatrix => {
            let mut d = ForwardDynamics::new(m);
            position_stage(m, x, &mut d).unwrap();
            crb(m, &mut d);
            let mut bar = ForwardDynamicsBar::new(m);
            let mut k = 0;
            for i in 0..nv {
                for j in 0..=i {
                    bar.qm[i * nv + j] = yb[k];
                    k += 1;
                }
            }
            crb_vjp(m, &d, &mut bar);
            position_stage_vjp(m, x, &d, &mut bar).unwrap();
            out.copy_from_slice(&bar.q);
        }
        Stage::Acceleration => {
            let (q, rest) = x.split_at(nq);
            let (qd, rest) = rest.split_at(nv);
            let (tau, fe) = rest.split_at(nv);
            let mut d = ForwardDynamics::new(m);
            forward_dynamics(m, q, qd, tau, &forces(fe, nl), MassMatrixMode::Refresh, &mut d).unwrap();
            let mut bar = ForwardDynamicsBar::new(m);
            // The stages' adjoints in reverse, with the pose and twist cotangents injected the
            // way contact's adjoint injects them.
            bar.qacc.copy_from_slice(&yb[..nv]);
            acceleration_stage_vjp(m, qd, &d, MassMatrixMode::Refresh, &mut bar).unwrap();
            for i in 0..nl {
                bar.cvel[i] += Motion::from_slice(&yb[nv + 12 * nl + 6 * i..]);
            }
            velocity_stage_vjp(m, qd, &d, &mut bar).unwrap();
            for i in 0..nl {
                bar.kinematics.pose[i].accumulate(&transform(&yb[nv + 12 * i..]));
            }
            position_stage_vjp(m, q, &d, &mut bar).unwrap();
            out[..nq].copy_from_slice(&bar.q);
            out[nq..nq + nv].copy_from_slice(&bar.qd);
            out[nq + nv..nq + 2 * nv].copy_from_slice(&bar.qfrc);
            for i in 0..nl {
                out[nq + 2 * nv + 6 * i..nq + 2 * nv + 6 * i + 6].copy_from_slice(&bar.cfrc_ext[i].to_array());
            }
        }
        Stage::CachedAcceleration => {
            let (q0, rest) = x.split_at(nq);
            let (q, rest) = rest.split_at(nq);
            let (qd, tau) = rest.split_at(nv);
            let zero = vec![0.0; nv];
            let mut d = ForwardDynamics::new(m);
            forward_dynamics(m, q0, &zero, &zero, &[], MassMatrixMode::Refresh, &mut d).unwrap();
            let at_q0 = d.clone();
            forward_dynamics(m, q, qd, tau, &[], MassMatrixMode::Cached, &mut d).unwrap();
            let mut bar = ForwardDynamicsBar::new(m);
            // Reverse sweep: the later (cached) substep first, then the one that formed H.
            bar.qacc.copy_from_slice(yb);
            forward_dynamics_vjp(m, q, qd, &d, MassMatrixMode::Cached, &mut bar).unwrap();
            out[nq..2 * nq].copy_from_slice(&bar.q);
            out[2 * nq..2 * nq + nv].copy_from_slice(&bar.qd);
            out[2 * nq + nv..].copy_from_slice(&bar.qfrc);
            bar.q.iter_mut().for_each(|v| *v = 0.0);
            bar.qacc.iter_mut().for_each(|v| *v = 0.0);
            forward_dynamics_vjp(m, q0, &zero, &at_q0, MassMatrixMode::Refresh, &mut bar).unwrap();
            out[..nq].copy_from_slice(&bar.q);
        }
    }
    out
}

/// A random tree, a random state and, per stage, the flattened input point.
fn random_input(f: &StageFn, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
    let m = &f.model;
    let s = random_state(m, rng);
    let nl = m.links.len();
    let mut x = s.q.clone();
    match f.stage {
        Stage::Kinematics | Stage::MassMatrix => {}
        Stage::Velocities => x.extend(&s.qd),
        Stage::Bias => {
            x.extend(&s.qd);
            x.extend(standard_normal_vec(rng, 6 * nl));
        }
        Stage::Acceleration => {
            x.extend(&s.qd);
            x.extend(standard_normal_vec(rng, m.nv));
            x.extend(standard_normal_vec(rng, 6 * nl));
        }
        Stage::CachedAcceleration => {
            let s1 = random_state(m, rng);
            x.extend(&s1.q);
            x.extend(&s1.qd);
            x.extend(standard_normal_vec(rng, m.nv));
        }
    }
    x
}

/// The dot-product test of one stage. One degenerate case is told apart: H(q) is constant for
/// some trees (a single hinge, translations only: no relative orientation changes), so its
/// Jacobian is analytically zero and both exact numbers are pure rounding noise, which the
/// harness's relative tolerance (relative to that same noise) cannot judge. For the mass matrix
/// only, if the dual oracle finds ⟨ȳ, J·u⟩ zero to working precision — below 1e-12 ≈ 4500ε of
/// the forward scale ‖ȳ‖₁‖H‖_∞‖u‖₁ — the adjoint must be zero to that same precision.
fn check_stage(f: &StageFn, x: &[f64], rng: &mut rand_chacha::ChaCha8Rng) -> Result<(), TestCaseError> {
    let u = standard_normal_vec(rng, f.input_dim());
    let yb = standard_normal_vec(rng, f.output_dim());
    let vjp = |x: &[f64], yb: &[f64]| stage_vjp(f, x, yb);
    let mut opts = DotOptions::default();
    if matches!(f.stage, Stage::Acceleration | Stage::CachedAcceleration) {
        // q̈ comes out of a solve with H, which amplifies the rounding of each evaluation by up
        // to κ(H) (backward-stable Cholesky: relative forward error ≲ c·n·ε·κ(H), Higham,
        // *Accuracy and Stability of Numerical Algorithms*, 2nd ed., Thm 10.4). Random trees
        // reach κ ~ 10⁵ (light links far from the world origin, about which the free-joint
        // twists are taken), so the finite-difference noise level η is scaled by κ(H) at the
        // configuration where H is formed (the first nq inputs of both stages).
        opts.fd.relative_noise *= condition_number(&f.model, &x[..f.model.nq]).max(1.0);
    }
    match dot_product_test(f, vjp, x, &u, &yb, &opts) {
        Ok(_) => Ok(()),
        Err(e) if f.stage == Stage::MassMatrix => {
            let y = f.eval_f64(x);
            let l1 = |v: &[f64]| v.iter().map(|a| a.abs()).sum::<f64>();
            let scale = l1(&yb) * y.iter().fold(0.0f64, |m, a| m.max(a.abs())) * l1(&u);
            let (_, ju) = shac_oracles::dual::jvp(f, x, &u);
            let dual: f64 = yb.iter().zip(&ju).map(|(a, b)| a * b).sum();
            let adjoint: f64 = vjp(x, &yb).iter().zip(&u).map(|(a, b)| a * b).sum();
            if dual.abs() <= 1e-12 * scale && adjoint.abs() <= 1e-12 * scale {
                Ok(())
            } else {
                Err(TestCaseError::fail(e.to_string()))
            }
        }
        Err(e) => Err(TestCaseError::fail(e.to_string())),
    }
}

/// κ(H(q)) = λ_max/λ_min of the mass matrix.
fn condition_number(m: &Model, q: &[f64]) -> f64 {
    let mut d = ForwardDynamics::new(m);
    position_stage(m, q, &mut d).unwrap();
    crb(m, &mut d);
    let e = DMatrix::from_row_slice(m.nv, m.nv, &d.qm).symmetric_eigenvalues();
    e.max() / e.min()
}

const STAGES: [Stage; 6] =
    [Stage::Kinematics, Stage::Velocities, Stage::Bias, Stage::MassMatrix, Stage::Acceleration, Stage::CachedAcceleration];

/// dq/dt as a function of (q, q̇) under the convention of `sim::kinematics`: quaṫ = ½(0, ω)⊗quat
/// for ball and free joints, ṗ = v + ω × p for a free joint, q̇ itself otherwise. Written here
/// independently of the library, so the velocity tests check the documented convention.
fn position_derivative(m: &Model, q: &[f64], qd: &[f64]) -> Vec<f64> {
    let mut dq = vec![0.0; m.nq];
    let quat_rate = |quat: &[f64], w: Vector3<f64>, out: &mut [f64]| {
        let v = Vector3::new(quat[1], quat[2], quat[3]);
        let d = v.cross(&w) * -1.0 + w * quat[0];
        out[0] = -0.5 * w.dot(&v);
        out[1] = 0.5 * d.x;
        out[2] = 0.5 * d.y;
        out[3] = 0.5 * d.z;
    };
    for l in &m.links {
        let j = &l.joint;
        let (qs, vs) = (j.q_start, j.v_start);
        match j.kind {
            JointType::Free => {
                let w = Vector3::new(qd[vs], qd[vs + 1], qd[vs + 2]);
                let p = Vector3::new(q[qs], q[qs + 1], q[qs + 2]);
                let pd = Vector3::new(qd[vs + 3], qd[vs + 4], qd[vs + 5]) + w.cross(&p);
                dq[qs..qs + 3].copy_from_slice(pd.as_slice());
                quat_rate(&q[qs + 3..qs + 7], w, &mut dq[qs + 3..qs + 7]);
            }
            JointType::Ball => quat_rate(&q[qs..qs + 4], Vector3::new(qd[vs], qd[vs + 1], qd[vs + 2]), &mut dq[qs..qs + 4]),
            JointType::Revolute | JointType::Prismatic => dq[qs] = qd[vs],
            JointType::Fixed => {}
        }
    }
    dq
}

/// Forward kinematics on dual numbers along q + ε·dq.
fn kinematics_along(m: &Model, q: &[f64], dq: &[f64]) -> Kinematics<Dual64> {
    let qd: Vec<Dual64> = q.iter().zip(dq).map(|(a, b)| Dual64::new(*a, *b)).collect();
    let mut kin = Kinematics::new(m);
    forward_kinematics(m, &qd, &mut kin).unwrap();
    kin
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Every stage and the composed q̈ (fresh and cached H) pass the dot-product test against
    /// both oracles on a random tree of 1–6 links and a random state.
    #[test]
    fn stages_pass_dot_product_test(s in seed()) {
        let mut rng = seeded_rng(s);
        let model = random_tree(&mut rng, 6);
        for stage in STAGES {
            let f = StageFn { model: model.clone(), stage };
            let x = random_input(&f, &mut rng);
            check_stage(&f, &x, &mut rng)?;
        }
    }

    /// H is symmetric positive definite, and ½q̇ᵀ(H − diag armature)q̇ = Σ ½ vᵢᵀIᵢvᵢ.
    /// Tolerance: both sides sum O(nv²) products of O(1) numbers; 1e-11 relative.
    #[test]
    fn mass_matrix_is_spd_and_kinetic_energy_hessian(s in seed()) {
        let mut rng = seeded_rng(s);
        let m = random_tree(&mut rng, 6);
        let st = random_state(&m, &mut rng);
        let nv = m.nv;
        let mut d = ForwardDynamics::new(&m);
        position_stage(&m, &st.q, &mut d).unwrap();
        crb(&m, &mut d);
        let kin = &d.kinematics;
        let h = &d.qm;
        let hm = DMatrix::from_row_slice(nv, nv, h);
        prop_assert_eq!(&hm, &hm.transpose());
        let eig = hm.clone().symmetric_eigenvalues();
        prop_assert!(eig.min() > 0.0, "H not positive definite: eigenvalues {eig:?}");
        let mut v = vec![Motion::zero(); m.links.len()];
        body_velocities(&m, kin, &st.qd, &mut v).unwrap();
        let ke: f64 = (0..m.links.len()).map(|i| 0.5 * v[i].dot(&kin.inertia[i].apply(&v[i]))).sum();
        let mut arm = vec![0.0; nv];
        for l in &m.links {
            for k in 0..l.joint.kind.nv() {
                arm[l.joint.v_start + k] = l.joint.armature;
            }
        }
        let qhq: f64 = (0..nv).map(|i| (0..nv).map(|j| st.qd[i] * (h[i * nv + j] - if i == j { arm[i] } else { 0.0 }) * st.qd[j]).sum::<f64>()).sum();
        let scale: f64 = (0..nv).map(|i| (0..nv).map(|j| (st.qd[i] * h[i * nv + j] * st.qd[j]).abs()).sum::<f64>()).sum();
        prop_assert!((0.5 * qhq - ke).abs() <= 1e-11 * (scale + ke.abs()), "½q̇ᵀHq̇ = {} but KE = {}", 0.5 * qhq, ke);
    }

    /// The twists are the time derivatives of the poses along dq/dt(q, q̇) of the documented
    /// convention: ω = vee(Ṙ Rᵀ), v = ṗ − ω × p (dual numbers; agreement to 1e-12 relative).
    #[test]
    fn twists_are_pose_derivatives(s in seed()) {
        let mut rng = seeded_rng(s);
        let m = random_tree(&mut rng, 6);
        let st = random_state(&m, &mut rng);
        let dk = kinematics_along(&m, &st.q, &position_derivative(&m, &st.q, &st.qd));
        let mut kin = Kinematics::new(&m);
        forward_kinematics(&m, &st.q, &mut kin).unwrap();
        let mut v = vec![Motion::zero(); m.links.len()];
        body_velocities(&m, &kin, &st.qd, &mut v).unwrap();
        for (i, pose) in dk.pose.iter().enumerate() {
            let r = pose.rot.map(|d| d.re);
            let rdot = pose.rot.map(|d| d.eps);
            let w = rdot * r.transpose();
            let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            let p = pose.pos.map(|d| d.re);
            let vel = pose.pos.map(|d| d.eps) - omega.cross(&p);
            let tol = 1e-12 * (1.0 + v[i].ang.norm() + v[i].lin.norm()) * (1.0 + p.norm()) * 10.0;
            prop_assert!((omega - v[i].ang).norm() <= tol, "link {i}: ω {omega:?} vs {:?}", v[i].ang);
            prop_assert!((vel - v[i].lin).norm() <= tol, "link {i}: v {vel:?} vs {:?}", v[i].lin);
        }
    }

    /// With q̇ = 0 the bias is the gravity force g(q), and g(q)·q̇ = dU/dt along dq/dt(q, q̇) for
    /// U = −Σ mᵢ g·cᵢ(q) (dual numbers; 1e-12 relative to Σ|terms|).
    #[test]
    fn bias_at_rest_is_potential_gradient(s in seed()) {
        let mut rng = seeded_rng(s);
        let m = random_tree(&mut rng, 6);
        let st = random_state(&m, &mut rng);
        let d = bias_at(&m, &st.q, &vec![0.0; m.nv], &vec![Force::zero(); m.links.len()]);
        let power: f64 = d.qfrc_bias.iter().zip(&st.qd).map(|(g, v)| g * v).sum();
        let mag: f64 = d.qfrc_bias.iter().zip(&st.qd).map(|(g, v)| (g * v).abs()).sum();
        let dk = kinematics_along(&m, &st.q, &position_derivative(&m, &st.q, &st.qd));
        let g = m.gravity.map(Dual64::from);
        let du: Dual64 = m.links.iter().enumerate().map(|(i, l)| {
            let com = dk.pose[i].transform_point(&l.inertia.com.map(Dual64::from));
            -g.dot(&com) * l.inertia.mass
        }).fold(Dual64::from(0.0), |a, b| a + b);
        prop_assert!((power - du.eps).abs() <= 1e-12 * (mag + du.eps.abs()) * 10.0 + 1e-14, "g·q̇ = {power}, dU/dt = {}", du.eps);
    }

    /// Free flight of a floating tree without gravity or armature conserves the spatial momentum
    /// Σ Iᵢvᵢ: its time derivative along (dq/dt(q, q̇), q̈) from forward dynamics is zero (dual
    /// numbers; 1e-10 relative to the size of the terms Iᵢv̇ᵢ, which carry the solve's rounding).
    #[test]
    fn floating_tree_conserves_momentum(s in seed()) {
        let mut rng = seeded_rng(s);
        let opts = RandomTree { min_links: 1, max_links: 6, free_root: true, nested_free: true, armature: false, massless_links: false, gravity: Vector3::zeros() };
        let m = random_tree_with(&mut rng, &opts);
        let st = random_state(&m, &mut rng);
        let mut d = ForwardDynamics::new(&m);
        let zero = vec![0.0; m.nv];
        forward_dynamics(&m, &st.q, &st.qd, &zero, &[], MassMatrixMode::Refresh, &mut d).unwrap();
        let dk = kinematics_along(&m, &st.q, &position_derivative(&m, &st.q, &st.qd));
        let qd: Vec<Dual64> = st.qd.iter().zip(&d.qacc).map(|(a, b)| Dual64::new(*a, *b)).collect();
        let mut v = vec![Motion::zero(); m.links.len()];
        body_velocities(&m, &dk, &qd, &mut v).unwrap();
        let mut h = Force::<Dual64>::zero();
        let mut mag = 0.0;
        for (inertia, vi) in dk.inertia.iter().zip(&v) {
            let hi = inertia.apply(vi);
            mag += hi.to_array().iter().map(|x| x.eps.abs() + x.re.abs()).sum::<f64>();
            h += hi;
        }
        for x in h.to_array() {
            prop_assert!(x.eps.abs() <= 1e-10 * mag, "dh/dt = {} (scale {mag})", x.eps);
        }
    }
}

/// The builder rejects bad links with errors that name the link and the reason, and the
/// dynamics reject bad lengths and non-finite states instead of panicking.
#[test]
fn bad_input_is_reported() {
    use nalgebra::Matrix3;
    use shac::sim::builder::{BuildError, LinkSpec, ModelBuilder};
    use shac::sim::dynamics::DynamicsError;
    use shac::sim::state::StateError;
    let mut b = ModelBuilder::new();
    assert!(matches!(b.add_link(LinkSpec::new("a", Some(0), JointType::Revolute)), Err(BuildError::BadParent { parent: 0, count: 0, .. })));
    assert!(matches!(
        b.add_link(LinkSpec::new("a", None, JointType::Revolute).axis(Vector3::zeros())),
        Err(BuildError::BadAxis { .. })
    ));
    let bad_inertia = LinkSpec::new("a", None, JointType::Ball).inertia(1.0, Vector3::zeros(), -Matrix3::identity());
    assert!(matches!(b.add_link(bad_inertia), Err(BuildError::BadInertia { .. })));
    let neg_mass = LinkSpec::new("a", None, JointType::Ball).inertia(-1.0, Vector3::zeros(), Matrix3::identity());
    assert!(matches!(b.add_link(neg_mass), Err(BuildError::BadInertia { .. })));
    b.add_link(LinkSpec::new("a", None, JointType::Revolute).armature(0.1)).unwrap();
    let m = b.build();
    let mut d = ForwardDynamics::new(&m);
    let err = forward_dynamics(&m, &[0.0, 0.0], &[0.0], &[0.0], &[], MassMatrixMode::Refresh, &mut d).unwrap_err();
    assert_eq!(err, DynamicsError::State(StateError::WrongLength { what: "q", expected: 1, found: 2 }));
    let err = forward_dynamics(&m, &[f64::NAN], &[0.0], &[0.0], &[], MassMatrixMode::Refresh, &mut d).unwrap_err();
    assert!(matches!(err, DynamicsError::SingularMassMatrix { .. } | DynamicsError::NonFinite { .. }), "{err}");
    // A massless link without armature has a singular mass matrix.
    let mut b = ModelBuilder::new();
    b.add_link(LinkSpec::new("a", None, JointType::Revolute).inertia(0.0, Vector3::zeros(), Matrix3::zeros())).unwrap();
    let m = b.build();
    let mut d = ForwardDynamics::new(&m);
    let err = forward_dynamics(&m, &[0.0], &[0.0], &[0.0], &[], MassMatrixMode::Refresh, &mut d).unwrap_err();
    assert!(matches!(&err, DynamicsError::SingularMassMatrix { dof: 0, body, .. } if body == "a"), "{err}");
    assert!(err.to_string().contains("dof 0 (joint") && err.to_string().contains("of body \"a\""), "{err}");
}

/// The map T(q) from our velocities to MuJoCo's, q̇_mj = T q̇_ours, dof by dof (see
/// fixtures/mujoco/README.md): hinge and slide 1; ball ω_body = R_Jᵀ ω_anchor; free (ω, v at the
/// world origin) ↦ (v + ω × p, Rᵀω) with p and R the body's position and rotation.
fn velocity_map<T: RealField + Copy>(m: &Model, q: &[T]) -> DMatrix<T> {
    use shac::sim::kinematics::unit_quat_to_rotation;
    let mut t = DMatrix::<T>::zeros(m.nv, m.nv);
    for l in &m.links {
        let (qs, vs) = (l.joint.q_start, l.joint.v_start);
        match l.joint.kind {
            JointType::Revolute | JointType::Prismatic => t[(vs, vs)] = T::one(),
            JointType::Ball => {
                let r = unit_quat_to_rotation(&q[qs..qs + 4]);
                t.view_mut((vs, vs), (3, 3)).copy_from(&r.transpose());
            }
            JointType::Free => {
                let r = unit_quat_to_rotation(&q[qs + 3..qs + 7]);
                let p = Vector3::new(q[qs], q[qs + 1], q[qs + 2]);
                t.view_mut((vs, vs), (3, 3)).copy_from(&(-shac::spatial::skew(&p)));
                t.view_mut((vs, vs + 3), (3, 3)).copy_from(&nalgebra::Matrix3::identity());
                t.view_mut((vs + 3, vs), (3, 3)).copy_from(&r.transpose());
            }
            JointType::Fixed => {}
        }
    }
    t
}

fn fixture_numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("a JSON array").iter().map(|x| x.as_f64().expect("a number")).collect()
}

/// The mass matrix and bias forces agree with MuJoCo's (`mj_fullM`, `qfrc_bias`) on every
/// fixture model and state (fixtures/mujoco: the task models and six random trees with hinge,
/// slide, ball and free joints and random gravity), after mapping MuJoCo's velocity convention
/// to ours: H − A = Tᵀ(M − A)T and c = Tᵀ(c_mj + (M − A)Ṫq̇) with q̇_mj = T q̇ and A the
/// armature (which MuJoCo adds in its own coordinates), Ṫ from dual numbers along dq/dt(q, q̇).
///
/// For the hinge-and-slide models (cartpole, hopper, half-cheetah) q̈ with τ = qfrc_passive is
/// compared with MuJoCo's qacc as well.
///
/// Tolerance 1e-9 relative to the norm (floor 1): both sides are exact formulas evaluated in
/// double precision (rounding ≈ 1e-14, times κ(M) ≲ 10⁴ for q̈); MuJoCo's principal-axes inertia
/// round trip contributes ≈ 1e-12 (see `mass_properties_match_mujoco`). An error in the dynamics
/// is of order 1.
#[test]
fn dynamics_match_mujoco() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/mujoco");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("fixtures/mujoco exists")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    assert!(files.len() >= 11, "fixtures missing: run fixtures/mujoco/make_fixtures.py");
    let (mut compared, mut compared_qacc) = (0, 0);
    for file in files {
        let fx: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let source = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(fx["source"].as_str().unwrap());
        let m = shac::sim::mjcf::load_file(source).unwrap_or_else(|e| panic!("{e}"));
        let nv = m.nv;
        let mut arm = vec![0.0; nv];
        for l in &m.links {
            for k in 0..l.joint.kind.nv() {
                arm[l.joint.v_start + k] = l.joint.armature;
            }
        }
        for (s, state) in fx["states"].as_array().unwrap().iter().enumerate() {
            let q = fixture_numbers(&state["qpos"]);
            let qvel = DVector::from_vec(fixture_numbers(&state["qvel"]));
            let rows: Vec<f64> = state["mass_matrix"].as_array().unwrap().iter().flat_map(fixture_numbers).collect();
            let m_phys = DMatrix::from_row_slice(nv, nv, &rows) - DMatrix::from_diagonal(&DVector::from_vec(arm.clone()));
            let c_mj = DVector::from_vec(fixture_numbers(&state["qfrc_bias"]));
            let t = velocity_map::<f64>(&m, &q);
            let qd = t.clone().lu().solve(&qvel).expect("T is invertible");
            let dq = position_derivative(&m, &q, qd.as_slice());
            let qdual: Vec<Dual64> = q.iter().zip(&dq).map(|(a, b)| Dual64::new(*a, *b)).collect();
            let tdot = velocity_map::<Dual64>(&m, &qdual).map(|d| d.eps);
            let h_expected = t.transpose() * &m_phys * &t;
            let c_expected = t.transpose() * (c_mj + &m_phys * tdot * &qd);

            let mut d = ForwardDynamics::new(&m);
            forward_dynamics(&m, &q, qd.as_slice(), &vec![0.0; nv], &[], MassMatrixMode::Refresh, &mut d).unwrap();
            let h = DMatrix::from_row_slice(nv, nv, &d.qm) - DMatrix::from_diagonal(&DVector::from_vec(arm.clone()));
            let c = DVector::from_vec(d.qfrc_bias.clone());
            let (eh, ec) = ((&h - &h_expected).norm(), (&c - &c_expected).norm());
            assert!(
                eh <= 1e-9 * h_expected.norm().max(1.0),
                "{} state {s}: mass matrix differs from MuJoCo's by {eh:e}\nours {h:.6}\nMuJoCo {h_expected:.6}",
                file.display()
            );
            assert!(
                ec <= 1e-9 * c_expected.norm().max(1.0),
                "{} state {s}: bias forces differ from MuJoCo's by {ec:e}\nours {c:.6}\nMuJoCo {c_expected:.6}",
                file.display()
            );
            // With hinges and slides only, the conventions coincide (T = 1) and armature means the
            // same, so the accelerations compare directly: q̈ = M⁻¹(qfrc_passive − c).
            if m.links.iter().all(|l| matches!(l.joint.kind, JointType::Revolute | JointType::Prismatic | JointType::Fixed)) {
                let tau = fixture_numbers(&state["qfrc_passive"]);
                forward_dynamics(&m, &q, qd.as_slice(), &tau, &[], MassMatrixMode::Refresh, &mut d).unwrap();
                let qacc = DVector::from_vec(fixture_numbers(&state["qacc"]));
                let e = (DVector::from_vec(d.qacc.clone()) - &qacc).norm();
                assert!(e <= 1e-9 * qacc.norm().max(1.0), "{} state {s}: q̈ differs from MuJoCo's qacc by {e:e}", file.display());
                compared_qacc += 1;
            }
            compared += 1;
        }
    }
    assert!(compared >= 33, "compared only {compared} states");
    assert!(compared_qacc >= 9, "compared q̈ in only {compared_qacc} states");
}
