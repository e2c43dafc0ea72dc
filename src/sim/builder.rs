//! A programmatic model builder, and random articulated trees and states for property tests and
//! benches.
//!
//! ```
//! use nalgebra::{Isometry3, Matrix3, Vector3};
//! use shac::sim::builder::{LinkSpec, ModelBuilder};
//! use shac::sim::model::JointType;
//!
//! let mut b = ModelBuilder::new();
//! let cart = b.add_link(LinkSpec::new("cart", None, JointType::Prismatic).axis(Vector3::x())).unwrap();
//! let pole = LinkSpec::new("pole", Some(cart), JointType::Revolute)
//!     .axis(Vector3::y())
//!     .inertia(1.0, Vector3::new(0.0, 0.0, 0.5), Matrix3::identity() * 0.02)
//!     .armature(0.1);
//! b.add_link(pole).unwrap();
//! let model = b.build();
//! assert_eq!((model.nq, model.nv), (2, 2));
//! ```

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

use super::model::{BodyInertia, ContactParams, Joint, JointType, Link, Model};
use super::state::State;

/// Why a link was rejected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The parent index does not name an earlier link.
    #[error("link `{link}`: parent {parent} is not an earlier link (there are {count})")]
    BadParent {
        /// The link's name.
        link: String,
        /// The parent index given.
        parent: usize,
        /// How many links exist so far.
        count: usize,
    },
    /// A revolute or prismatic axis is zero or not finite.
    #[error("link `{link}`: joint axis {axis:?} is zero or not finite")]
    BadAxis {
        /// The link's name.
        link: String,
        /// The axis given.
        axis: [f64; 3],
    },
    /// Mass, centre of mass, inertia or armature is not physical.
    #[error("link `{link}`: {reason}")]
    BadInertia {
        /// The link's name.
        link: String,
        /// What is wrong.
        reason: String,
    },
}

/// One link and its joint, with named defaults: axis z, x_pj = identity, mass 1 kg at the link
/// origin with I_c = 0.01·1 kg·m², no armature, damping or stiffness.
#[derive(Clone, Debug)]
pub struct LinkSpec {
    /// Name (used for the body and the joint).
    pub name: String,
    /// Parent link, or `None` for the world.
    pub parent: Option<usize>,
    /// Joint type.
    pub kind: JointType,
    /// Joint axis in the joint frame (normalised on `add_link`).
    pub axis: Vector3<f64>,
    /// The joint frame in the parent's frame.
    pub x_pj: Isometry3<f64>,
    /// Mass, com and rotational inertia in the link frame.
    pub inertia: BodyInertia,
    /// Armature on each dof (kg·m² or kg).
    pub armature: f64,
    /// Viscous damping on each dof.
    pub damping: f64,
}

impl LinkSpec {
    /// A link with the defaults above.
    pub fn new(name: &str, parent: Option<usize>, kind: JointType) -> Self {
        LinkSpec {
            name: name.to_string(),
            parent,
            kind,
            axis: Vector3::z(),
            x_pj: Isometry3::identity(),
            inertia: BodyInertia { mass: 1.0, com: Vector3::zeros(), inertia: Matrix3::identity() * 0.01 },
            armature: 0.0,
            damping: 0.0,
        }
    }
    /// Sets the joint axis.
    pub fn axis(mut self, axis: Vector3<f64>) -> Self {
        self.axis = axis;
        self
    }
    /// Sets x_pj.
    pub fn x_pj(mut self, x_pj: Isometry3<f64>) -> Self {
        self.x_pj = x_pj;
        self
    }
    /// Sets mass (kg), centre of mass (m, link frame) and inertia about it (kg·m², link axes).
    pub fn inertia(mut self, mass: f64, com: Vector3<f64>, inertia: Matrix3<f64>) -> Self {
        self.inertia = BodyInertia { mass, com, inertia };
        self
    }
    /// Sets the armature.
    pub fn armature(mut self, armature: f64) -> Self {
        self.armature = armature;
        self
    }
    /// Sets the damping.
    pub fn damping(mut self, damping: f64) -> Self {
        self.damping = damping;
        self
    }
}

/// Builds a [`Model`] link by link (parents first). Gravity (0, 0, −9.81) m/s², no contacts,
/// actuators or muscles unless set.
#[derive(Clone, Debug)]
pub struct ModelBuilder {
    model: Model,
}

impl Default for ModelBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl ModelBuilder {
    /// An empty model.
    pub fn new() -> Self {
        ModelBuilder {
            model: Model {
                links: vec![],
                nq: 0,
                nv: 0,
                gravity: Vector3::new(0.0, 0.0, -9.81),
                contacts: vec![],
                contact: ContactParams { ke: 0.0, kd: 0.0, kf: 0.0, mu: 0.0 },
                actuators: vec![],
                muscles: vec![],
                tendons: vec![],
                medium: Default::default(),
                timestep: None,
                qpos0: vec![],
            },
        }
    }

    /// Sets gravity (m/s², world frame).
    pub fn gravity(mut self, g: Vector3<f64>) -> Self {
        self.model.gravity = g;
        self
    }

    /// Appends a link, checking its parent, axis and inertia; returns its index.
    pub fn add_link(&mut self, spec: LinkSpec) -> Result<usize, BuildError> {
        let count = self.model.links.len();
        let name = spec.name.clone();
        if let Some(p) = spec.parent {
            if p >= count {
                return Err(BuildError::BadParent { link: name, parent: p, count });
            }
        }
        let mut axis = spec.axis;
        if matches!(spec.kind, JointType::Revolute | JointType::Prismatic) {
            let n = axis.norm();
            if !(n > 0.0 && n.is_finite()) {
                return Err(BuildError::BadAxis { link: name, axis: [axis.x, axis.y, axis.z] });
            }
            axis /= n;
        }
        check_inertia(&spec.inertia).map_err(|reason| BuildError::BadInertia { link: name.clone(), reason })?;
        if !(spec.armature >= 0.0 && spec.armature.is_finite()) {
            return Err(BuildError::BadInertia { link: name, reason: format!("armature {} is negative or not finite", spec.armature) });
        }
        let joint = Joint {
            name: spec.name.clone(),
            kind: spec.kind,
            axis,
            q_start: self.model.nq,
            v_start: self.model.nv,
            stiffness: 0.0,
            damping: spec.damping,
            armature: spec.armature,
            target: 0.0,
            range: None,
            limit_ke: 0.0,
            limit_kd: 0.0,
        };
        self.model.nq += spec.kind.nq();
        self.model.nv += spec.kind.nv();
        self.model.qpos0.extend_from_slice(match spec.kind {
            JointType::Free => &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0][..],
            JointType::Ball => &[1.0, 0.0, 0.0, 0.0][..],
            JointType::Revolute | JointType::Prismatic => &[0.0][..],
            JointType::Fixed => &[][..],
        });
        self.model.links.push(Link {
            name: spec.name,
            parent: spec.parent,
            joint,
            x_pj: spec.x_pj,
            inertia: spec.inertia,
            shapes: vec![],
        });
        Ok(count)
    }

    /// The finished model.
    pub fn build(self) -> Model {
        self.model
    }
}

/// Mass ≥ 0, finite com, I_c symmetric positive semi-definite (to 1e-9 relative: far above the
/// rounding of any file's decimal digits, far below a physical asymmetry).
fn check_inertia(b: &BodyInertia) -> Result<(), String> {
    if !(b.mass >= 0.0 && b.mass.is_finite()) {
        return Err(format!("mass {} is negative or not finite", b.mass));
    }
    if !b.com.iter().all(|v| v.is_finite()) || !b.inertia.iter().all(|v| v.is_finite()) {
        return Err("centre of mass or inertia is not finite".into());
    }
    let tol = 1e-9 * b.inertia.norm();
    if (b.inertia - b.inertia.transpose()).norm() > tol {
        return Err(format!("inertia {:?} is not symmetric", b.inertia));
    }
    if b.inertia.symmetric_eigenvalues().min() < -tol {
        return Err(format!("inertia {:?} is not positive semi-definite", b.inertia));
    }
    Ok(())
}

fn normal3<R: Rng + ?Sized>(rng: &mut R, sigma: f64) -> Vector3<f64> {
    Vector3::from_fn(|_, _| sigma * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng))
}

/// A uniformly random unit quaternion (w, x, y, z) (normalised Gaussian 4-vector).
pub fn random_unit_quaternion<R: Rng + ?Sized>(rng: &mut R) -> UnitQuaternion<f64> {
    loop {
        let v = normal3(rng, 1.0);
        let w: f64 = StandardNormal.sample(rng);
        let q = Quaternion::new(w, v.x, v.y, v.z);
        if q.norm() > 1e-3 {
            return UnitQuaternion::from_quaternion(q);
        }
    }
}

/// What [`random_tree_with`] draws.
#[derive(Clone, Copy, Debug)]
pub struct RandomTree {
    /// Links are drawn from `min_links`…`max_links` (at least 1).
    pub min_links: usize,
    /// See `min_links`.
    pub max_links: usize,
    /// Force the root joint to be free (a floating base).
    pub free_root: bool,
    /// Allow free joints below the root (floating bodies on floating bodies).
    pub nested_free: bool,
    /// Armature ∈ [0.01, 0.1] on every non-free dof (else none).
    pub armature: bool,
    /// Allow massless intermediate links (multi-joint chains); needs `armature`.
    pub massless_links: bool,
    /// Gravity (m/s²).
    pub gravity: Vector3<f64>,
}

impl Default for RandomTree {
    fn default() -> Self {
        RandomTree { min_links: 1, max_links: 6, free_root: false, nested_free: true, armature: true, massless_links: true, gravity: Vector3::new(0.0, 0.0, -9.81) }
    }
}

/// A random articulated tree of 1…`max_links` links with the defaults of [`RandomTree`].
pub fn random_tree<R: Rng + ?Sized>(rng: &mut R, max_links: usize) -> Model {
    random_tree_with(rng, &RandomTree { max_links, ..RandomTree::default() })
}

/// A random articulated tree, for property tests and benches:
/// - joint types drawn from free, ball, revolute, prismatic and fixed (at least one dof);
/// - random parents (half the time the previous link, so chains are common), random axes and
///   x_pj (rotation uniform, offset ~ N(0, 0.3²) m);
/// - multi-joint chains as MJCF makes them: with probability ¼ a non-free link is massless, its
///   child sits at its joint frame origin (x_pj a pure rotation);
/// - massive links: m ∈ [0.2, 2] kg, com ~ N(0, 0.1²) m, I_c = 0.01·(AAᵀ + ½·1) kg·m²;
/// - armature ∈ [0.01, 0.1] on every non-free dof, 0 on free dofs (the reference's rule).
///
/// H is then positive definite: without massless links every link has a full-rank inertia, so
/// Σ vᵢᵀIᵢvᵢ > 0 for q̇ ≠ 0; a massless link's dofs carry armature.
pub fn random_tree_with<R: Rng + ?Sized>(rng: &mut R, opts: &RandomTree) -> Model {
    let lo = opts.min_links.max(1);
    let n = rng.random_range(lo..=opts.max_links.max(lo));
    let mut b = ModelBuilder::new().gravity(opts.gravity);
    let mut massless_prev = false;
    for i in 0..n {
        let parent = if i == 0 {
            None
        } else if massless_prev || rng.random_range(0.0..1.0) < 0.5 {
            Some(i - 1)
        } else {
            Some(rng.random_range(0..i))
        };
        let mut kind = match rng.random_range(0..10) {
            0 | 1 => JointType::Free,
            2 | 3 => JointType::Ball,
            4..=6 => JointType::Revolute,
            7 | 8 => JointType::Prismatic,
            _ => JointType::Fixed,
        };
        if i > 0 && kind == JointType::Free && !opts.nested_free {
            kind = JointType::Ball;
        }
        if (i + 1 == n && b.model.nv == 0 && kind == JointType::Fixed) || (i == 0 && opts.free_root) {
            kind = if i == 0 && opts.free_root { JointType::Free } else { JointType::Revolute };
        }
        let rot = random_unit_quaternion(rng);
        let offset = if massless_prev && parent == Some(i - 1) { Vector3::zeros() } else { normal3(rng, 0.3) };
        let massless = opts.massless_links
            && opts.armature
            && kind != JointType::Free
            && kind != JointType::Fixed
            && i + 1 < n
            && rng.random_range(0.0..1.0) < 0.25;
        let mut spec = LinkSpec::new(&format!("link{i}"), parent, kind)
            .axis(normal3(rng, 1.0))
            .x_pj(Isometry3::from_parts(Translation3::from(offset), rot));
        spec.axis = if spec.axis.norm() < 1e-3 { Vector3::z() } else { spec.axis };
        if massless {
            spec = spec.inertia(0.0, Vector3::zeros(), Matrix3::zeros());
        } else {
            let a = Matrix3::from_fn(|_, _| <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng));
            let ic = (a * a.transpose() + Matrix3::identity() * 0.5) * 0.01;
            let ic = (ic + ic.transpose()) * 0.5;
            spec = spec.inertia(rng.random_range(0.2..2.0), normal3(rng, 0.1), ic);
        }
        if opts.armature && kind != JointType::Free {
            spec = spec.armature(rng.random_range(0.01..0.1));
        }
        b.add_link(spec).expect("random links are valid by construction");
        massless_prev = massless;
    }
    b.build()
}

/// A random state of `model`: free positions ~ N(0, 1) m, uniform unit quaternions, angles in
/// [−π, π], slides in [−0.5, 0.5] m, and q̇ ~ N(0, 1).
pub fn random_state<R: Rng + ?Sized>(model: &Model, rng: &mut R) -> State<f64> {
    let mut q = vec![0.0; model.nq];
    for link in &model.links {
        let j = &link.joint;
        let s = &mut q[j.q_start..j.q_start + j.kind.nq()];
        let quat = |s: &mut [f64], rng: &mut R| {
            let u = random_unit_quaternion(rng);
            s.copy_from_slice(&[u.w, u.i, u.j, u.k]);
        };
        match j.kind {
            JointType::Free => {
                s[..3].copy_from_slice(normal3(rng, 1.0).as_slice());
                quat(&mut s[3..], rng);
            }
            JointType::Ball => quat(s, rng),
            JointType::Revolute => s[0] = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            JointType::Prismatic => s[0] = rng.random_range(-0.5..0.5),
            JointType::Fixed => {}
        }
    }
    let qd = (0..model.nv).map(|_| StandardNormal.sample(rng)).collect();
    State { q, qd }
}
