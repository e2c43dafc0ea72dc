//! The simulator's local primitives: joint forces, ground contact, the integrator and the
//! muscle models. Each forward/adjoint pair passes the dot-product test against both oracles on
//! random inputs, on every side of every branch and a fixed margin away from each kink; then the
//! physical properties each law promises.
//!
//! **Margins from kinks.** The finite-difference oracle moves each input by at most
//! 2·η^{1/3}·max(1, |x|∞) ≈ 4.8·10⁻⁵·max(1, |x|∞) (η = 64ε, central differences at h and 2h;
//! oracles/src/fd.rs). Inputs are kept within |x|∞ ≤ 4, so every branch variable is placed at
//! least ~20× that distance (≥ 1/256 ≈ 3.9·10⁻³ in the variable's own units, or a relative
//! margin derived at each test) from its kink, and the finite difference never straddles one.

use nalgebra::{Isometry3, Matrix3, Quaternion, RealField, Vector3};
use proptest::prelude::*;
use shac::sim::check::{BallStepCheck, ContactForceCheck, MuscleForcesCheck, ScalarJointCheck};
use shac::sim::contact::*;
use shac::sim::dynamics::{ForwardDynamics, ForwardDynamicsBar};
use shac::sim::joint::*;
use shac::sim::model::*;
use shac_oracles::check::{dot_product_test_random, DotOptions};
use shac_oracles::montecarlo::seeded_rng;
use shac_oracles::strategies::{float_in, seed, symmetric_vec, unit_quaternion, unit_vector3};
use shac_oracles::GenericFunction;

// ---------------------------------------------------------------------------------------------
// Model fixtures

fn joint(kind: JointType, q_start: usize, v_start: usize) -> Joint {
    Joint {
        name: String::new(),
        kind,
        axis: Vector3::z(),
        q_start,
        v_start,
        stiffness: 0.0,
        damping: 0.0,
        armature: 0.0,
        target: 0.0,
        range: None,
        limit_ke: 0.0,
        limit_kd: 0.0,
    }
}

fn link(parent: Option<usize>, joint: Joint, shapes: Vec<Shape>) -> Link {
    Link {
        name: String::new(),
        parent,
        joint,
        x_pj: Isometry3::identity(),
        inertia: BodyInertia { mass: 1.0, com: Vector3::zeros(), inertia: Matrix3::identity() },
        shapes,
    }
}

/// Free root, revolute, ball and prismatic children; actuators on the revolute, a ball dof and
/// the prismatic (two on the prismatic, to exercise the sum). nq = 13, nv = 11.
fn four_joint_model(gains: &[f64]) -> Model {
    let g = |k: usize| gains[k % gains.len()];
    let mut links = vec![link(None, joint(JointType::Free, 0, 0), vec![])];
    for (kind, qs, vs) in
        [(JointType::Revolute, 7, 6), (JointType::Ball, 8, 7), (JointType::Prismatic, 12, 10)]
    {
        let mut j = joint(kind, qs, vs);
        j.stiffness = g(qs);
        j.damping = g(qs + 1);
        j.target = 0.1 * g(qs + 2);
        j.range = (kind != JointType::Ball).then_some((-0.4, 0.6));
        j.limit_ke = 10.0 * g(qs + 3);
        j.limit_kd = g(qs + 4);
        links.push(link(Some(0), j, vec![]));
    }
    let actuator = |dof: usize, gear: f64| Actuator { name: String::new(), dof, gear, tendon: None };
    Model {
        links,
        nq: 13,
        nv: 11,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        contacts: vec![],
        contact: ContactParams { ke: 1e4, kd: 1e3, kf: 1e3, mu: 0.9 },
        actuators: vec![
            actuator(6, g(1)),
            actuator(8, g(2)),
            actuator(10, g(3)),
            actuator(10, -g(4)),
        ],
        muscles: vec![],
        tendons: vec![],
        medium: Default::default(),
        timestep: None,
        qpos0: vec![0.0; 13],
    }
}

// ---------------------------------------------------------------------------------------------
// Joint forces

/// x = (w, x, y, z, ω) ↦ τ.
struct BallJoint(Joint);
impl GenericFunction for BallJoint {
    fn input_dim(&self) -> usize {
        7
    }
    fn output_dim(&self) -> usize {
        3
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let r = Quaternion::new(x[0], x[1], x[2], x[3]);
        ball_joint_force(&self.0, &r, &Vector3::new(x[4], x[5], x[6])).as_slice().to_vec()
    }
}

/// x = (q, q̇, ctrl) ↦ τ (nv): the passive stage's joint terms plus the actuators.
struct AllJoints(Model);

/// (passive joint forces + actuator forces) at x = (q, q̇, ctrl).
fn all_joint_forces<T: RealField + Copy>(m: &Model, x: &[T]) -> Vec<T> {
    let (nq, nv) = (m.nq, m.nv);
    let mut d = ForwardDynamics::<T>::new(m);
    shac::sim::passive::passive_forces(m, &x[..nq], &x[nq..nq + nv], &mut d);
    actuator_forces(m, &x[nq + nv..], &d.kinematics, &mut d.qfrc_actuator);
    d.qfrc_passive.iter().zip(&d.qfrc_actuator).map(|(a, b)| *a + *b).collect()
}
impl GenericFunction for AllJoints {
    fn input_dim(&self) -> usize {
        self.0.nq + self.0.nv + self.0.actuators.len()
    }
    fn output_dim(&self) -> usize {
        self.0.nv
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        all_joint_forces(&self.0, x)
    }
}

/// Where q sits relative to the range (lower, upper): 0 below, 1 inside, 2 above; `frac` in
/// [0, 1] places it, at least 1/64 from each bound (the kink margin, module docs).
fn place_in_region(region: usize, frac: f64, (lower, upper): (f64, f64)) -> f64 {
    let margin = 1.0 / 64.0;
    match region {
        0 => lower - margin - frac,
        1 => lower + margin + frac * (upper - lower - 2.0 * margin),
        _ => upper + margin + frac,
    }
}

fn scalar_joint_with(gains: &[f64], range: Option<(f64, f64)>) -> Joint {
    let mut j = joint(JointType::Revolute, 0, 0);
    j.stiffness = gains[0];
    j.damping = gains[1];
    j.target = gains[2] - 1.0;
    j.limit_ke = 100.0 * gains[3];
    j.limit_kd = gains[4];
    j.range = range;
    j
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Revolute/prismatic force: adjoint vs both oracles below, inside and above the range, and
    /// for an unlimited joint; the branch taken is the one intended.
    #[test]
    fn scalar_joint_force_adjoint(
        gains in proptest::collection::vec(float_in(0.0, 2.0), 5),
        lower in float_in(-1.5, -0.1), upper in float_in(0.1, 1.5),
        region in 0usize..4, frac in float_in(0.0, 1.0),
        qd in float_in(-3.0, 3.0), s in seed(),
    ) {
        let limited = region < 3;
        let j = scalar_joint_with(&gains, limited.then_some((lower, upper)));
        let q = if limited { place_in_region(region, frac, (lower, upper)) } else { 4.0 * frac - 2.0 };
        prop_assert_eq!(violated_bound(&j, q).is_some(), limited && region != 1);
        let f = ScalarJointCheck(j);
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &[q, qd], &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// The limit force pushes back into the range and vanishes inside it; limit damping acts only
    /// while violated; the reference variant equals dflex's formula (always-on limit damping) at
    /// every q.
    #[test]
    fn scalar_joint_limit_physics(
        gains in proptest::collection::vec(float_in(0.0, 2.0), 5),
        region in 0usize..3, frac in float_in(0.0, 1.0), qd in float_in(-3.0, 3.0),
    ) {
        let range = (-0.5, 0.75);
        let j = scalar_joint_with(&gains, Some(range));
        let q = place_in_region(region, frac, range);
        let mut free = j.clone();
        free.range = None;
        let limit = scalar_joint_force(&j, q, qd) - scalar_joint_force(&free, q, qd);
        let expected = match region {
            0 => j.limit_ke * (range.0 - q) - j.limit_kd * qd,
            1 => 0.0,
            _ => j.limit_ke * (range.1 - q) - j.limit_kd * qd,
        };
        // Tolerance: one rounding of each of the O(10²)-sized terms (100·ε relative to 10³).
        prop_assert!((limit - expected).abs() <= 1e-10, "limit {} vs {}", limit, expected);
        let reference = with_reference_limit_damping(&j);
        let bound_term = match region {
            0 => j.limit_ke * (range.0 - q),
            1 => 0.0,
            _ => j.limit_ke * (range.1 - q),
        };
        let dflex = -j.stiffness * (q - j.target) - j.damping * qd + bound_term - j.limit_kd * qd;
        // Same terms summed in another order: a few ε of the largest term (≤ 10³).
        prop_assert!((scalar_joint_force(&reference, q, qd) - dflex).abs() <= 1e-10);
    }

    /// Ball joint force: adjoint vs both oracles on random (not necessarily unit) quaternions.
    #[test]
    fn ball_joint_force_adjoint(
        gains in proptest::collection::vec(float_in(0.0, 2.0), 5),
        r in unit_quaternion(), w in symmetric_vec(3, 3.0), s in seed(),
    ) {
        let j = scalar_joint_with(&gains, None);
        let vjp = |_: &[f64], yb: &[f64]| {
            let (rb, wb) = ball_joint_force_vjp(&j, &Vector3::new(yb[0], yb[1], yb[2]));
            vec![rb.w, rb.i, rb.j, rb.k, wb.x, wb.y, wb.z]
        };
        let x = [r[0], r[1], r[2], r[3], w[0], w[1], w[2]];
        dot_product_test_random(&BallJoint(j.clone()), vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// All joints of a model at once (free, revolute, ball, prismatic, actuators), with each
    /// scalar joint in a random region of its range (−0.4, 0.6).
    #[test]
    fn joint_forces_adjoint(
        gains in proptest::collection::vec(float_in(0.0, 2.0), 7),
        regions in proptest::collection::vec(0usize..3, 2), fracs in proptest::collection::vec(float_in(0.0, 1.0), 2),
        r in unit_quaternion(), qd in symmetric_vec(11, 3.0), ctrl in symmetric_vec(4, 1.0),
        free_q in symmetric_vec(7, 1.0), s in seed(),
    ) {
        let model = four_joint_model(&gains);
        let mut q = free_q.clone();
        q.push(place_in_region(regions[0], fracs[0], (-0.4, 0.6)));
        q.extend_from_slice(&r);
        q.push(place_in_region(regions[1], fracs[1], (-0.4, 0.6)));
        let mut x = q.clone();
        x.extend_from_slice(&qd);
        x.extend_from_slice(&ctrl);
        let vjp = |x: &[f64], yb: &[f64]| {
            let mut bar = ForwardDynamicsBar::new(&model);
            bar.qfrc.copy_from_slice(yb);
            let d = ForwardDynamics::<f64>::new(&model);
            shac::sim::passive::passive_forces_vjp(&model, &x[..13], &d, &mut bar);
            let mut ctrl_bar = vec![0.0; model.actuators.len()];
            actuator_forces_vjp(&model, &x[13 + 11..], &d.kinematics, yb, &mut ctrl_bar, &mut bar.kinematics.pose, &mut bar.kinematics.subspace);
            [bar.q, bar.qd, ctrl_bar].concat()
        };
        dot_product_test_random(&AllJoints(model.clone()), vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
        // The free joint gets no joint force.
        let tau = all_joint_forces(&model, &[q.clone(), qd.clone(), ctrl.clone()].concat());
        prop_assert!(tau[..6].iter().all(|t| *t == 0.0));
    }
}

// ---------------------------------------------------------------------------------------------
// Ground contact

/// The reference tasks' contact materials (DiffRL's `envs/*.py`): ke, kd, kf, μ.
const MATERIALS: [ContactParams; 5] = [
    ContactParams { ke: 4e4, kd: 1e4, kf: 3e3, mu: 0.75 }, // Ant
    ContactParams { ke: 2e4, kd: 1e3, kf: 1e3, mu: 0.9 },  // Hopper
    ContactParams { ke: 2e4, kd: 1e3, kf: 1e3, mu: 1.0 },  // Cheetah
    ContactParams { ke: 2e4, kd: 5e3, kf: 1e3, mu: 0.75 }, // Humanoid
    ContactParams { ke: 5e3, kd: 2e3, kf: 1e3, mu: 0.5 },  // SNU humanoid
];

/// A contact state in the wanted regime. `depth` ∈ [0.01, 0.05] m (into or above the ground);
/// the tangential speed is s*·(1 ± ρ) with s* = μ·ke·d/kf the speed at the Coulomb cap and
/// ρ ∈ [0.1, 1]. Margin: the cap switch g = kf·|v_t| − μ·ke·d = ±ρ·μ·ke·d ≥ 10⁻³·μ·ke, while the
/// finite differences move g by at most 4.8·10⁻⁵·max(1, |x|∞)·(kf + μ·ke) ≤ 1.4·10⁻⁴·μ·ke for
/// these materials (kf ≤ 0.4·μ·ke, |x|∞ ≤ 2): a margin of 7. Depth and v_n keep ≥ 0.01 from 0
/// (a margin ≥ 100).
#[allow(clippy::too_many_arguments)]
fn contact_state(
    m: &ContactParams,
    offset: f64,
    in_contact: bool,
    approaching: bool,
    capped: bool,
    depth: f64,
    rho: f64,
    vn: f64,
    xy: [f64; 2],
    dir: [f64; 3],
) -> (Vector3<f64>, Vector3<f64>) {
    let z = if in_contact { offset - depth } else { offset + depth };
    let star = m.mu * m.ke * depth / m.kf;
    let speed = if capped { star * (1.0 + rho) } else { star * (1.0 - rho) };
    let t = Vector3::new(dir[0], dir[1], 0.0);
    let t = if t.norm() > 0.0 { t.normalize() } else { Vector3::x() };
    let vz = if approaching { -vn } else { vn };
    (Vector3::new(xy[0], xy[1], z), t * speed + Vector3::new(0.0, 0.0, vz))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Contact force adjoint vs both oracles in all eight regimes (on/off × approaching or not ×
    /// capped or not); the regime is the one intended. Out of contact the force is identically
    /// zero, so there the test asserts J = 0 exactly (allow_zero).
    #[test]
    fn contact_force_adjoint(
        mi in 0usize..5, offset in float_in(0.0, 0.1),
        in_contact: bool, approaching: bool, capped: bool,
        depth in float_in(0.01, 0.05), rho in float_in(0.1, 1.0), vn in float_in(0.01, 2.0),
        xy in symmetric_vec(2, 2.0), dir in unit_vector3(), s in seed(),
    ) {
        let m = MATERIALS[mi];
        let (p, v) = contact_state(&m, offset, in_contact, approaching, capped, depth, rho, vn, [xy[0], xy[1]], dir);
        let regime = contact_regime(&m, &p, &v, offset);
        prop_assert_eq!(regime, ContactRegime { in_contact, approaching, friction_capped: regime.friction_capped });
        if in_contact {
            prop_assert_eq!(regime.friction_capped, capped);
        }
        let opts = DotOptions { allow_zero: !in_contact, ..DotOptions::default() };
        let x = [p.x, p.y, p.z, v.x, v.y, v.z];
        let f = ContactForceCheck { params: m, offset };
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut seeded_rng(s), &opts)?;
    }

    /// The contact wrench about the world origin (force at the application point) and its
    /// adjoint, in contact in every friction and damping regime (margins as above).
    #[test]
    fn contact_wrench_adjoint(
        mi in 0usize..5, offset in float_in(0.0, 0.1), approaching: bool, capped: bool,
        depth in float_in(0.01, 0.05), rho in float_in(0.1, 1.0), vn in float_in(0.01, 2.0),
        xy in symmetric_vec(2, 2.0), dir in unit_vector3(), s in seed(),
    ) {
        struct Wrench(ContactParams, f64);
        impl GenericFunction for Wrench {
            fn input_dim(&self) -> usize { 6 }
            fn output_dim(&self) -> usize { 6 }
            fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
                let (t, f) = ground_contact_wrench(&self.0, &v3(x), &v3(&x[3..]), self.1);
                vec![t.x, t.y, t.z, f.x, f.y, f.z]
            }
        }
        let m = MATERIALS[mi];
        let (p, v) = contact_state(&m, offset, true, approaching, capped, depth, rho, vn, [xy[0], xy[1]], dir);
        let vjp = |x: &[f64], yb: &[f64]| {
            let (pb, vb) = ground_contact_wrench_vjp(&m, &v3(x), &v3(&x[3..]), offset, &v3(yb), &v3(&yb[3..]));
            vec![pb.x, pb.y, pb.z, vb.x, vb.y, vb.z]
        };
        let x = [p.x, p.y, p.z, v.x, v.y, v.z];
        dot_product_test_random(&Wrench(m, offset), vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// Physics: no force out of contact; the normal force grows with depth; friction opposes
    /// slip and never exceeds μ·ke·d; zero slip gives zero friction.
    #[test]
    fn contact_force_physics(
        mi in 0usize..5, offset in float_in(0.0, 0.1), depth in float_in(0.0, 0.05),
        extra in float_in(0.001, 0.05), v in symmetric_vec(3, 3.0), xy in symmetric_vec(2, 2.0),
    ) {
        let m = MATERIALS[mi];
        let v = Vector3::new(v[0], v[1], v[2]);
        let above = Vector3::new(xy[0], xy[1], offset + depth);
        prop_assert_eq!(ground_contact_force(&m, &above, &v, offset), Vector3::zeros());
        let shallow = Vector3::new(xy[0], xy[1], offset - depth);
        let deep = Vector3::new(xy[0], xy[1], offset - depth - extra);
        let (f1, f2) = (ground_contact_force(&m, &shallow, &v, offset), ground_contact_force(&m, &deep, &v, offset));
        prop_assert!(f2.z > f1.z && f2.z > 0.0);
        for (f, d) in [(f1, depth), (f2, depth + extra)] {
            let ft = Vector3::new(f.x, f.y, 0.0);
            // The cap holds to rounding: a relative 4ε of μ·ke·d.
            prop_assert!(ft.norm() <= m.mu * m.ke * d * (1.0 + 4.0 * f64::EPSILON));
            prop_assert!(ft.dot(&v) <= 0.0);
            prop_assert!(f.z >= m.ke * d * (1.0 - 4.0 * f64::EPSILON));
        }
        let no_slip = Vector3::new(0.0, 0.0, v.z);
        let f = ground_contact_force(&m, &deep, &no_slip, offset);
        prop_assert_eq!((f.x, f.y), (0.0, 0.0));
    }

    /// The wrench (p×F, F) and its adjoint, against both oracles.
    #[test]
    fn point_force_wrench_adjoint(x in symmetric_vec(6, 3.0), s in seed()) {
        struct Wrench;
        impl GenericFunction for Wrench {
            fn input_dim(&self) -> usize { 6 }
            fn output_dim(&self) -> usize { 6 }
            fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
                let (t, f) = point_force_wrench(&Vector3::new(x[0], x[1], x[2]), &Vector3::new(x[3], x[4], x[5]));
                vec![t.x, t.y, t.z, f.x, f.y, f.z]
            }
        }
        let vjp = |x: &[f64], yb: &[f64]| {
            let (p, f) = (Vector3::new(x[0], x[1], x[2]), Vector3::new(x[3], x[4], x[5]));
            let (pb, fb) = point_force_wrench_vjp(&p, &f, &Vector3::new(yb[0], yb[1], yb[2]), &Vector3::new(yb[3], yb[4], yb[5]));
            vec![pb.x, pb.y, pb.z, fb.x, fb.y, fb.z]
        };
        dot_product_test_random(&Wrench, vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }
}

/// Contact points from shapes: a sphere's centre, a capsule's two end points along its local x
/// and a box's eight corners, in the link frame, with their offsets.
#[test]
fn contact_points_from_shapes() {
    let pose = Isometry3::new(
        Vector3::new(0.1, 0.2, 0.3),
        Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    let shapes = vec![
        Shape { kind: ShapeKind::Sphere { radius: 0.05 }, pose },
        Shape { kind: ShapeKind::Capsule { radius: 0.04, half_length: 0.2 }, pose },
    ];
    let boxed = vec![Shape {
        kind: ShapeKind::Box { half_extents: Vector3::new(0.1, 0.2, 0.3) },
        pose: Isometry3::identity(),
    }];
    let links = vec![
        link(None, joint(JointType::Free, 0, 0), shapes),
        link(Some(0), joint(JointType::Fixed, 7, 6), boxed),
    ];
    let pts = contact_points(&links);
    assert_eq!(pts.len(), 1 + 2 + 8);
    let close = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() < 1e-15;
    assert!(close(pts[0].local, Vector3::new(0.1, 0.2, 0.3)) && pts[0].offset == 0.05);
    // A quarter turn about z maps local x to y.
    assert!(close(pts[1].local, Vector3::new(0.1, 0.0, 0.3)) && pts[1].offset == 0.04);
    assert!(close(pts[2].local, Vector3::new(0.1, 0.4, 0.3)) && pts[2].link == 0);
    let corners: Vec<_> = pts[3..].iter().map(|c| (c.link, c.offset, c.local)).collect();
    for sx in [-0.1, 0.1] {
        for sy in [-0.2, 0.2] {
            for sz in [-0.3, 0.3] {
                assert!(corners
                    .iter()
                    .any(|&(l, o, p)| l == 1 && o == 0.0 && close(p, Vector3::new(sx, sy, sz))));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Integrator

use shac::sim::integrate::*;

/// The substeps of the reference tasks (DiffRL's `envs/*.py`: dt = 1/60 over 4, 16 or 48 substeps) and a
/// coarse 1/60.
const SUBSTEPS: [f64; 4] = [1.0 / 240.0, 1.0 / 960.0, 1.0 / 2880.0, 1.0 / 60.0];


fn quat(x: &[f64]) -> Quaternion<f64> {
    Quaternion::new(x[0], x[1], x[2], x[3])
}
fn v3<T: nalgebra::Scalar + Copy>(x: &[T]) -> Vector3<T> {
    Vector3::new(x[0], x[1], x[2])
}

/// x = (q, q̇, q̈) ↦ (q', q̇').
struct ScalarStep(f64);
impl GenericFunction for ScalarStep {
    fn input_dim(&self) -> usize {
        3
    }
    fn output_dim(&self) -> usize {
        2
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (q, qd) = integrate_scalar(x[0], x[1], x[2], self.0);
        vec![q, qd]
    }
}

/// x = (q, q̇, q̈) of a whole model ↦ (q', q̇').
struct JointsStep(Model, f64);
impl GenericFunction for JointsStep {
    fn input_dim(&self) -> usize {
        self.0.nq + 2 * self.0.nv
    }
    fn output_dim(&self) -> usize {
        self.0.nq + self.0.nv
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let (nq, nv) = (self.0.nq, self.0.nv);
        let (mut q, mut qd) = (vec![x[0]; nq], vec![x[0]; nv]);
        integrate_joints(&self.0, &x[..nq], &x[nq..nq + nv], &x[nq + nv..], self.1, &mut q, &mut qd);
        q.extend(qd);
        q
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Scalar step adjoint vs both oracles.
    #[test]
    fn integrate_scalar_adjoint(x in symmetric_vec(3, 4.0), hi in 0usize..4, s in seed()) {
        let h = SUBSTEPS[hi];
        let vjp = |_: &[f64], yb: &[f64]| {
            let (a, b, c) = integrate_scalar_vjp(h, yb[0], yb[1]);
            vec![a, b, c]
        };
        dot_product_test_random(&ScalarStep(h), vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// Ball step adjoint vs both oracles, on unit quaternions and on quaternions off the unit
    /// sphere (the normalisation's adjoint must hold there too).
    #[test]
    fn integrate_ball_adjoint(
        r in unit_quaternion(), scale in float_in(0.5, 2.0), w in symmetric_vec(3, 4.0),
        a in symmetric_vec(3, 4.0), hi in 0usize..4, s in seed(),
    ) {
        let h = SUBSTEPS[hi];
        let mut x: Vec<f64> = r.iter().map(|c| c * scale).collect();
        x.extend(w.iter().chain(&a));
        let f = BallStepCheck { h };
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// The whole-model step (free, revolute, ball, prismatic) adjoint vs both oracles.
    #[test]
    fn integrate_joints_adjoint(
        free_p in symmetric_vec(3, 2.0), r_free in unit_quaternion(), r_ball in unit_quaternion(),
        scalars in symmetric_vec(2, 1.0), qd in symmetric_vec(11, 4.0), qdd in symmetric_vec(11, 4.0),
        hi in 0usize..4, s in seed(),
    ) {
        let model = four_joint_model(&[1.0]);
        let h = SUBSTEPS[hi];
        let mut x = free_p.clone();
        x.extend_from_slice(&r_free);
        x.push(scalars[0]);
        x.extend_from_slice(&r_ball);
        x.push(scalars[1]);
        x.extend(qd.iter().chain(&qdd));
        let vjp = |x: &[f64], yb: &[f64]| {
            let mut bar = ForwardDynamicsBar::new(&model);
            integrate_joints_vjp(&model, &x[..13], &x[13..24], &x[24..], h, (&yb[..13], &yb[13..]), &mut bar);
            [bar.q, bar.qd, bar.qacc].concat()
        };
        dot_product_test_random(&JointsStep(model.clone(), h), vjp, &x, &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// |r'| = 1 after many steps; for a constant ω each step rotates by exactly 2·atan(|ω|h/2)
    /// about ω (r_N = R⊗r₀, ω in the parent frame), which agrees with |ω|·N·h to first order:
    /// the gap is at most N·(|ω|h)³/12.
    #[test]
    fn integrate_rotation_constant_omega(
        r0 in unit_quaternion(), axis in unit_vector3(), speed in float_in(0.1, 6.0),
        hi in 0usize..4, steps in 1usize..200,
    ) {
        let h = SUBSTEPS[hi];
        let omega = v3(&axis) * speed;
        // Keep the total angle below 3 < π, where the measured angle (w ≥ 0) does not wrap.
        let per_step = 2.0 * (speed * h / 2.0).atan();
        let steps = steps.min((3.0 / per_step) as usize);
        let mut r = quat(&r0);
        for _ in 0..steps {
            r = integrate_rotation(&r, &omega, h);
        }
        // Each step renormalises: |r| = 1 to a few ε.
        prop_assert!((r.norm() - 1.0).abs() <= 8.0 * f64::EPSILON);
        let rel = r * quat(&r0).conjugate();
        let rel = if rel.w < 0.0 { -rel } else { rel };
        let angle = 2.0 * rel.imag().norm().atan2(rel.w);
        let exact = steps as f64 * per_step;
        // Rounding: each of ≤ 200 steps adds a few ε to r, so ~10³ε in the angle.
        prop_assert!((angle - exact).abs() <= 1e3 * f64::EPSILON, "angle {} vs {}", angle, exact);
        if rel.imag().norm() > 1e-6 {
            prop_assert!((rel.imag().normalize() - v3(&axis)).norm() <= 1e-9);
        }
        let first_order = speed * steps as f64 * h;
        prop_assert!((angle - first_order).abs() <= steps as f64 * (speed * h).powi(3) / 12.0 + 1e3 * f64::EPSILON);
    }

    /// Semi-implicit Euler on a 1-D mass–spring q̈ = −ω²q is symplectic: the modified energy
    /// H̃ = ½q̇² + ½ω²q² − ½hω²·q·q̇ is conserved exactly, and since |H̃ − E| ≤ ½hω·E the true
    /// energy E stays within the factor (1 ± hω/2)/(1 ∓ hω/2) of its start forever.
    #[test]
    fn integrate_scalar_energy_bounded(
        q0 in float_in(-1.0, 1.0), v0 in float_in(-1.0, 1.0), omega in float_in(0.5, 20.0), hi in 0usize..4,
    ) {
        prop_assume!(q0 != 0.0 || v0 != 0.0);
        let h = SUBSTEPS[hi];
        let energy = |q: f64, v: f64| 0.5 * v * v + 0.5 * omega * omega * q * q;
        let e0 = energy(q0, v0);
        let (lo, hi_ratio) = ((1.0 - h * omega / 2.0) / (1.0 + h * omega / 2.0), (1.0 + h * omega / 2.0) / (1.0 - h * omega / 2.0));
        let (mut q, mut v) = (q0, v0);
        for _ in 0..5000 {
            (q, v) = integrate_scalar(q, v, -omega * omega * q, h);
            let ratio = energy(q, v) / e0;
            // Rounding over 5000 steps: ≤ 10⁴ ε relative.
            prop_assert!(ratio >= lo - 1e4 * f64::EPSILON && ratio <= hi_ratio + 1e4 * f64::EPSILON, "E/E0 = {}", ratio);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Muscles

use shac::sim::muscle::*;

/// x = (L, L̇, a) ↦ T.
struct Tension(HillMuscle);
impl GenericFunction for Tension {
    fn input_dim(&self) -> usize {
        3
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![self.0.tension(x[0], x[1], x[2])]
    }
}

/// x = (u, a) ↦ a'.
struct Activation(HillMuscle, f64);
impl GenericFunction for Activation {
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![self.0.next_activation(x[0], x[1], self.1)]
    }
}

fn points_of<T: nalgebra::Scalar + Copy>(x: &[T]) -> Vec<Vector3<T>> {
    x.chunks(3).map(v3).collect()
}

/// The normalised fibre length on either side of the passive onset l̃ = 1 (margin 0.05) and
/// the normalised fibre velocity in the three pieces of f_V, 0.3 from the kink at ṽ = −1
/// (f_V is C¹ at ṽ = 0; 0.05 from it all the same). The margins are derived where used.
fn fibre_length_in(region: usize, frac: f64) -> f64 {
    if region == 0 {
        0.5 + 0.45 * frac
    } else {
        1.05 + 0.45 * frac
    }
}
fn fibre_velocity_in(region: usize, frac: f64) -> f64 {
    match region {
        0 => -2.0 + 0.7 * frac,
        1 => -0.7 + 0.65 * frac,
        _ => 0.05 + 1.95 * frac,
    }
}

fn hill(f0: f64, l_opt: f64, l_ts: f64, pen: f64) -> HillMuscle {
    HillMuscle::new("test", f0, l_opt, l_ts, pen).expect("valid test muscle")
}

/// A path of n via points, consecutive ones 0.25–0.5 m apart (|coordinates| ≤ 2.5), on links
/// drawn from 0..3, so both crossing and same-link segments occur.
fn muscle_path() -> impl Strategy<Value = (Vec<ViaPoint>, Vec<f64>, Vec<f64>)> {
    (2usize..=5)
        .prop_flat_map(|n| {
            (
                proptest::collection::vec(0usize..3, n),
                symmetric_vec(3, 0.5),
                proptest::collection::vec((unit_vector3(), float_in(0.25, 0.5)), n - 1),
                symmetric_vec(3 * n, 0.5),
            )
        })
        .prop_map(|(links, start, steps, velocities)| {
            let mut p = v3(&start);
            let mut points = start.clone();
            for (dir, len) in steps {
                p += v3(&dir) * len;
                points.extend_from_slice(p.as_slice());
            }
            let path =
                links.into_iter().map(|link| ViaPoint { link, local: Vector3::zeros() }).collect();
            (path, points, velocities)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Hill tension adjoint vs both oracles on every side of the passive onset and in all three
    /// force–velocity pieces. Margins: L = l_ts + l̃·l_opt·cos α ≤ 0.9 and |L̇| ≤ 6 = |x|∞, so
    /// the finite differences move L by ≤ 4.8·10⁻⁵·6 = 2.9·10⁻⁴, i.e. l̃ by ≤ 3.3·10⁻³
    /// (l_opt·cos α ≥ 0.088), 15× below its 0.05 margin; ṽ moves by ≤ 3.3·10⁻⁴, far below 0.3.
    #[test]
    fn hill_tension_adjoint(
        f0 in float_in(50.0, 2000.0), l_opt in float_in(0.1, 0.3), l_ts in float_in(0.0, 0.4),
        pen in float_in(0.0, 0.5), lr in 0usize..2, vr in 0usize..3,
        lf in float_in(0.0, 1.0), vf in float_in(0.0, 1.0), a in float_in(0.0, 1.0), s in seed(),
    ) {
        let m = hill(f0, l_opt, l_ts, pen);
        let (l, v) = (fibre_length_in(lr, lf), fibre_velocity_in(vr, vf));
        let proj = l_opt * pen.cos();
        let x = [l_ts + l * proj, v * proj * m.curves.max_speed, a];
        prop_assert!((m.normalised_fibre_length(x[0]) - l).abs() < 1e-12);
        prop_assert_eq!(m.curves.passive_force_length(l) > 0.0, lr == 1);
        prop_assert_eq!(m.curves.force_velocity(v) == 0.0, vr == 0);
        let vjp = |x: &[f64], yb: &[f64]| {
            let (a, b, c) = m.tension_vjp(x[0], x[1], x[2], yb[0]);
            vec![a, b, c]
        };
        // Below optimal length at over-maximal shortening speed the tension is identically 0.
        let opts = DotOptions { allow_zero: lr == 0 && vr == 0, ..DotOptions::default() };
        dot_product_test_random(&Tension(m), vjp, &x, &mut seeded_rng(s), &opts)?;
    }

    /// Activation dynamics adjoint vs both oracles while activating (u > a) and deactivating
    /// (u < a), |u − a| ≥ 1/64 (the finite differences move u − a by ≤ 10⁻⁴); a' lies between a
    /// and u.
    #[test]
    fn hill_activation_adjoint(
        x in float_in(0.0, 1.0), y in float_in(0.0, 1.0), activating: bool, hi in 0usize..4, s in seed(),
    ) {
        let gap = 1.0 / 64.0;
        let lo = x * (1.0 - gap);
        let hi_value = lo + gap + y * (1.0 - gap - lo);
        let (u, a) = if activating { (hi_value, lo) } else { (lo, hi_value) };
        let (m, h) = (hill(500.0, 0.1, 0.2, 0.1), SUBSTEPS[hi]);
        let next = m.next_activation(u, a, h);
        prop_assert!(next >= u.min(a) && next <= u.max(a));
        let vjp = |x: &[f64], yb: &[f64]| {
            let (ub, ab) = m.next_activation_vjp(x[0], x[1], h, yb[0]);
            vec![ub, ab]
        };
        dot_product_test_random(&Activation(m, h), vjp, &[u, a], &mut seeded_rng(s), &DotOptions::default())?;
    }

    /// The reference's linear model along a random path: adjoint vs both oracles; each crossing
    /// segment pulls its ends together with exactly a·F_max; the forces sum to zero.
    #[test]
    fn linear_muscle_point_forces((path, p, v) in muscle_path(), a in float_in(0.0, 1.0), f_max in float_in(10.0, 700.0), s in seed()) {
        let m = LinearMuscle { max_force: f_max };
        let crossing = (0..path.len() - 1).filter(|&k| path[k].link != path[k + 1].link).count();
        let mut x = p.clone();
        x.extend(v.iter().chain([a].iter()));
        // No crossing segment: the forces are identically zero.
        let opts = DotOptions { allow_zero: crossing == 0 || a == 0.0, ..DotOptions::default() };
        let f = MuscleForcesCheck { model: m, path: path.clone() };
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut seeded_rng(s), &opts)?;
        let forces = muscle_point_forces(&m, &path, &points_of(&p), &points_of(&v), a);
        check_equal_and_opposite(&forces, a * f_max)?;
        if crossing == 1 && path.len() == 2 {
            prop_assert!((forces[0].norm() - a * f_max).abs() <= 4.0 * f64::EPSILON * f_max);
        }
    }

    /// The Hill model along a random path, its l̃ and ṽ placed in each region by choosing l_ts
    /// and v_max from the geometry. Margins: |x|∞ ≤ 2.5, so each coordinate moves by
    /// ≤ 1.2·10⁻⁴; a segment (≥ 0.25 m) by ≤ 4.2·10⁻⁴, its direction by ≤ 1.7·10⁻³; hence
    /// δL/L ≤ 1.7·10⁻³ and δl̃ ≤ 1.7·10⁻³/(ρ·cos α) ≤ 6.4·10⁻³ (l_opt = ρL, ρ ≥ 0.3,
    /// cos α ≥ 0.88), 8× below its 0.05 margin; with |ΔṖ| ≤ 2.7, δL̇ ≤ 4·(1.7·10⁻³·2.7 +
    /// 4.2·10⁻⁴) ≤ 0.02, so with |L̇| ≥ 0.5, δṽ/|ṽ| ≤ 0.04 and δṽ ≤ 0.052 at |ṽ| = 1.3, 5.8×
    /// below its 0.3 margin.
    #[test]
    fn hill_muscle_point_forces(
        (path, p, v) in muscle_path(), a in float_in(0.0, 1.0), rho in float_in(0.3, 0.6),
        pen in float_in(0.0, 0.5), lr in 0usize..2, vr in 0usize..3,
        lf in float_in(0.0, 1.0), vf in float_in(0.0, 1.0), s in seed(),
    ) {
        let (points, mut velocities) = (points_of(&p), points_of(&v));
        let (length, mut speed) = path_length_and_speed(&points, &velocities);
        if speed.abs() < 0.5 {
            // Stretch the last segment: Ṗ_{n−1} += û_{n−2} raises L̇ by exactly 1, so |L̇| ≥ 0.5.
            let n = points.len();
            velocities[n - 1] += (points[n - 1] - points[n - 2]).normalize();
            speed = path_length_and_speed(&points, &velocities).1;
        }
        let (l, vt) = (fibre_length_in(lr, lf), fibre_velocity_in(vr, vf));
        if speed.signum() != vt.signum() {
            velocities.iter_mut().for_each(|w| *w = -*w);
            speed = -speed;
        }
        let l_opt = rho * length;
        let mut m = hill(800.0, l_opt, length - l * l_opt * pen.cos(), pen);
        m.curves.max_speed = speed / (vt * l_opt * pen.cos());
        prop_assert!((m.normalised_fibre_velocity(speed) - vt).abs() < 1e-12);
        let crossing = (0..path.len() - 1).any(|k| path[k].link != path[k + 1].link);
        let mut x: Vec<f64> = points.iter().chain(&velocities).flat_map(|w| [w.x, w.y, w.z]).collect();
        x.push(a);
        let zero = !crossing || (lr == 0 && (vr == 0 || a == 0.0));
        let opts = DotOptions { allow_zero: zero, ..DotOptions::default() };
        let f = MuscleForcesCheck { model: m, path: path.clone() };
        dot_product_test_random(&f, |x, yb| f.vjp(x, yb), &x, &mut seeded_rng(s), &opts)?;
        let forces = muscle_point_forces(&m, &path, &points, &velocities, a);
        // T ≤ f0·(f_len + f_PE(1.5)) ≈ 2.3·f0 here, so 3·f0 bounds every pair's magnitude.
        check_equal_and_opposite(&forces, m.max_isometric_force * 3.0)?;
    }
}

/// Σ F = 0: each crossing segment contributes an equal and opposite pair. Rounding: each sum
/// adds ≤ 2n terms of magnitude ≤ `scale`, so |Σ F| ≤ 16ε·scale for n ≤ 5.
fn check_equal_and_opposite(forces: &[Vector3<f64>], scale: f64) -> Result<(), TestCaseError> {
    let net: Vector3<f64> = forces.iter().sum();
    prop_assert!(net.norm() <= 16.0 * f64::EPSILON * scale.max(1.0), "net force {}", net.norm());
    Ok(())
}

/// The curves' landmarks (Thelen 2003): f_L(1) = 1 is the peak; f_V(0) = 1, f_V(−1) = 0 and
/// f_V rises toward f_len; f_PE(1) = 0 and f_PE(1 + ε₀) = 1; the isometric tension at optimal
/// length and full activation is f0·cos α.
#[test]
fn hill_curve_landmarks() {
    let k = ForceCurves::default();
    assert_eq!(k.active_force_length(1.0), 1.0);
    assert!(k.active_force_length(0.7) < 1.0 && k.active_force_length(1.3) < 1.0);
    assert_eq!(k.force_velocity(0.0), 1.0);
    assert_eq!(k.force_velocity(-1.0), 0.0);
    let mut last = 0.0;
    for i in 0..400 {
        let v = -1.0 + i as f64 * 0.01 + 0.005;
        let f = k.force_velocity(v);
        assert!(f > last && f < k.lengthening_max, "f_V not rising below f_len at {v}");
        last = f;
    }
    assert_eq!(k.passive_force_length(1.0), 0.0);
    // exp and division: a few ε.
    assert!((k.passive_force_length(1.0 + k.passive_strain) - 1.0).abs() < 1e-14);
    let m = hill(1000.0, 0.1, 0.2, 0.3);
    let iso: f64 = m.tension(0.2 + 0.1 * 0.3f64.cos(), 0.0, 1.0);
    assert!((iso - 1000.0 * 0.3f64.cos()).abs() < 1e-10);
}

/// SNU/MASS parameters: lm = 1 puts the fibre at its optimal length in the reference pose; bad
/// parameters are typed errors naming the muscle.
#[test]
fn hill_from_mass_parameters() {
    let unit = Muscle {
        name: "L_Soleus".into(),
        path: vec![],
        f0: 1000.0,
        lm: 1.0,
        lt: 0.2,
        lmax: -0.1,
        pen_angle: 0.2,
    };
    let m = HillMuscle::from_mass(&unit, 0.5).expect("valid");
    assert!((m.normalised_fibre_length(0.5f64) - 1.0).abs() < 1e-14);
    assert!((m.tendon_slack_length - 0.1).abs() < 1e-15);
    let bad = Muscle { f0: -1.0, ..unit.clone() };
    let err = HillMuscle::from_mass(&bad, 0.5).unwrap_err();
    assert!(matches!(err, MuscleParamError::NonPositive { field: "f0", .. }));
    assert!(err.to_string().contains("L_Soleus"));
    let steep = Muscle { pen_angle: 2.0, ..unit.clone() };
    assert!(matches!(HillMuscle::from_mass(&steep, 0.5), Err(MuscleParamError::Pennation { .. })));
    assert!(HillMuscle::from_mass(&unit, f64::NAN).is_err());
}

/// The reference variant of a whole model changes only the scalar joints' damping terms.
#[test]
fn reference_limit_damping_all_joints() {
    let model = four_joint_model(&[0.5, 1.5, 2.0]);
    let reference = with_reference_limit_damping_all(&model);
    for (a, b) in model.links.iter().zip(&reference.links) {
        match a.joint.kind {
            JointType::Revolute | JointType::Prismatic => {
                assert_eq!(b.joint.damping, a.joint.damping + a.joint.limit_kd);
                assert_eq!(b.joint.limit_kd, 0.0);
            }
            _ => {
                assert_eq!((b.joint.damping, b.joint.limit_kd), (a.joint.damping, a.joint.limit_kd))
            }
        }
    }
}

/// The contact force acts at the lowest point of the sphere: p − n·offset.
#[test]
fn contact_application_point_is_lowest_point() {
    let p = Vector3::new(0.3, -0.2, 0.5);
    assert_eq!(contact_application_point(&p, 0.1), Vector3::new(0.3, -0.2, 0.4));
}
