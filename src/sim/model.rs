//! The immutable description of an articulated system (MuJoCo's `mjModel`, Featherstone's
//! "model"): links, joints, inertias, shapes, contact points, actuators and muscles.
//!
//! Every link has exactly one joint to its parent (a kinematic tree, Featherstone 2008 §4.1).
//! A MuJoCo body with several joints becomes a chain of links, the intermediate ones massless,
//! as in dflex and without changing the kinematics:
//!
//! - the link frame sits at the joint anchor; `x_pj` places the joint frame in the parent link's
//!   frame before the joint moves (Featherstone's X_J·X_T split: child = parent · x_pj · X_J(q));
//! - inertia and shapes are expressed in the link frame.
//!
//! Units are SI throughout: metres, kilograms, seconds, radians, newtons. The world is z-up,
//! as in MJCF, with gravity (0, 0, −9.81) m/s² unless the model says otherwise.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// The joint types (MuJoCo's `mjtJoint`, plus fixed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum JointType {
    /// Six degrees of freedom: position (3) and unit quaternion (4, ordered w, x, y, z as in
    /// MuJoCo) in q; six velocity coordinates in q̇ (their frame is the simulator's convention,
    /// documented in `sim::kinematics`).
    Free,
    /// Three rotational degrees of freedom: unit quaternion (4, w x y z) in q, angular velocity
    /// (3) in q̇.
    Ball,
    /// One rotation about `axis` (MJCF "hinge").
    Revolute,
    /// One translation along `axis` (MJCF "slide").
    Prismatic,
    /// No motion: the link is welded to its parent.
    Fixed,
}

impl JointType {
    /// Number of position coordinates nq of this joint.
    pub fn nq(self) -> usize {
        match self {
            JointType::Free => 7,
            JointType::Ball => 4,
            JointType::Revolute | JointType::Prismatic => 1,
            JointType::Fixed => 0,
        }
    }
    /// Number of velocity coordinates (degrees of freedom) nv of this joint.
    pub fn nv(self) -> usize {
        match self {
            JointType::Free => 6,
            JointType::Ball => 3,
            JointType::Revolute | JointType::Prismatic => 1,
            JointType::Fixed => 0,
        }
    }
}

/// A joint and its passive and limit parameters.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Name, from the model file (may be empty).
    pub name: String,
    /// The joint type.
    pub kind: JointType,
    /// Unit axis in the joint frame (revolute and prismatic; ignored otherwise).
    pub axis: Vector3<f64>,
    /// Offset of this joint's coordinates in q.
    pub q_start: usize,
    /// Offset of this joint's degrees of freedom in q̇.
    pub v_start: usize,
    /// Stiffness ke toward `target` (N/m or N·m/rad); for a ball joint, toward the identity.
    pub stiffness: f64,
    /// Viscous damping kd (N·s/m or N·m·s/rad) on every degree of freedom of the joint.
    pub damping: f64,
    /// Armature (kg·m² or kg) added to the mass-matrix diagonal of every dof of the joint.
    pub armature: f64,
    /// Spring target position (revolute and prismatic).
    pub target: f64,
    /// Position limits (lower, upper) for revolute and prismatic joints, if limited.
    pub range: Option<(f64, f64)>,
    /// Limit stiffness (penalty on violation).
    pub limit_ke: f64,
    /// Limit damping, applied only while the limit is violated. (The reference applies it at
    /// every instant; models that reproduce that add it to `damping` explicitly.)
    pub limit_kd: f64,
}

/// A collision/visual primitive, in its link's frame.
#[derive(Clone, Debug)]
pub enum ShapeKind {
    /// A sphere of the given radius, centred at the shape origin.
    Sphere { radius: f64 },
    /// A capsule along the shape's local x axis from −half_length to +half_length, with radius.
    Capsule { radius: f64, half_length: f64 },
    /// A box with the given half extents along the shape's local axes.
    Box { half_extents: Vector3<f64> },
}

/// A shape and its pose in the link frame.
#[derive(Clone, Debug)]
pub struct Shape {
    /// Geometry.
    pub kind: ShapeKind,
    /// Pose of the shape in the link frame.
    pub pose: Isometry3<f64>,
}

/// Rigid-body inertia about the centre of mass, in the link frame.
#[derive(Clone, Debug)]
pub struct BodyInertia {
    /// Mass (kg). Zero for the massless links of a multi-joint body.
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in the link frame's axes (kg·m²).
    pub inertia: Matrix3<f64>,
}

/// One link of the tree: its joint, where the joint sits on the parent, its inertia and shapes.
#[derive(Clone, Debug)]
pub struct Link {
    /// Name of the MJCF body this link belongs to.
    pub name: String,
    /// Parent link index; `None` for a link attached to the world. Parents precede children.
    pub parent: Option<usize>,
    /// The joint to the parent.
    pub joint: Joint,
    /// X_pj: the joint frame in the parent link's frame (or in the world), before joint motion.
    pub x_pj: Isometry3<f64>,
    /// Inertia in the link frame.
    pub inertia: BodyInertia,
    /// Shapes in the link frame.
    pub shapes: Vec<Shape>,
}

/// A ground-contact point fixed on a link (dflex's `Model.collide`): sphere centres, capsule end
/// points and box corners, each with the radius to subtract from its height.
#[derive(Clone, Debug)]
pub struct ContactPoint {
    /// The link the point is fixed on.
    pub link: usize,
    /// Position in the link frame (m).
    pub local: Vector3<f64>,
    /// Offset subtracted along the ground normal (the sphere/capsule radius; 0 for a box corner).
    pub offset: f64,
}

/// Ground penalty-contact parameters (dflex's shape material).
#[derive(Clone, Copy, Debug)]
pub struct ContactParams {
    /// Normal stiffness ke (N/m).
    pub ke: f64,
    /// Normal damping kd (N·s/m per metre of depth).
    pub kd: f64,
    /// Viscous friction coefficient kf (N·s/m).
    pub kf: f64,
    /// Coulomb cap μ on friction, relative to the elastic normal force.
    pub mu: f64,
}

/// A motor: generalised force gear·u on one degree of freedom.
#[derive(Clone, Debug)]
pub struct Actuator {
    /// Name, from the model file.
    pub name: String,
    /// The degree of freedom (index into q̇) it drives; for a tendon actuator unused (the
    /// forces go through the tendon's moment arms instead): the first dof of a fixed tendon's
    /// joints, 0 for a spatial tendon.
    pub dof: usize,
    /// Gear ratio: τ = gear·u.
    pub gear: f64,
    /// The tendon it pulls (index into [`Model::tendons`]; MJCF `<motor tendon=…>`) with
    /// F = gear·u, τ = Jᵀ F (`sim::joint::actuator_forces`), or `None` for a joint actuator.
    pub tendon: Option<usize>,
}

/// A via point of a muscle path, fixed on a link.
#[derive(Clone, Debug)]
pub struct ViaPoint {
    /// The link.
    pub link: usize,
    /// Position in the link frame (m).
    pub local: Vector3<f64>,
}

/// A muscle–tendon unit (SNU/MASS format) with its via-point path.
#[derive(Clone, Debug)]
pub struct Muscle {
    /// Name.
    pub name: String,
    /// Path, origin first.
    pub path: Vec<ViaPoint>,
    /// Maximum isometric force f0 (N).
    pub f0: f64,
    /// Optimal fibre length lm (normalised in MASS; as read).
    pub lm: f64,
    /// Tendon slack length lt (as read).
    pub lt: f64,
    /// Maximum length lmax (as read).
    pub lmax: f64,
    /// Pennation angle (rad).
    pub pen_angle: f64,
}

/// The whole model. Immutable once built; simulation state lives elsewhere.
#[derive(Clone, Debug)]
pub struct Model {
    /// Links in topological order (parents first).
    pub links: Vec<Link>,
    /// Number of position coordinates.
    pub nq: usize,
    /// Number of degrees of freedom.
    pub nv: usize,
    /// Gravity (m/s²), world frame.
    pub gravity: Vector3<f64>,
    /// Ground contact points (empty when the ground is off).
    pub contacts: Vec<ContactPoint>,
    /// Ground contact parameters.
    pub contact: ContactParams,
    /// Motors.
    pub actuators: Vec<Actuator>,
    /// Muscles.
    pub muscles: Vec<Muscle>,
    /// Fixed and spatial tendons (`sim::tendon`; from MJCF `<tendon>`, else empty).
    pub tendons: Vec<crate::sim::tendon::Tendon>,
    /// The fluid medium (`sim::fluid`; from MJCF `<option density viscosity wind>`, else none).
    pub medium: crate::sim::fluid::Medium,
    /// Default simulation timestep from the model file (s), if it gave one.
    pub timestep: Option<f64>,
    /// The reference configuration (MuJoCo's `qpos0`): hinge and slide 0, ball identity, and a
    /// free joint at the pose the model file gives its body. A free joint's `x_pj` is the
    /// identity: its pose lives in q only.
    pub qpos0: Vec<f64>,
}

impl Model {
    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.inertia.mass).sum()
    }

    /// The link index of the first link whose name is `name`.
    pub fn link_by_name(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// The parent of each degree of freedom (MuJoCo's `dof_parentid`): the previous dof of the
    /// same joint, else the last dof of the nearest ancestor link that has one, else `None`.
    /// Every parent precedes its child, so H has branch-induced sparsity over this tree.
    pub fn dof_parents(&self) -> Vec<Option<usize>> {
        let mut last: Vec<Option<usize>> = vec![None; self.links.len()];
        let mut out = vec![None; self.nv];
        for (i, link) in self.links.iter().enumerate() {
            let mut prev = link.parent.and_then(|p| last[p]);
            for (k, slot) in out.iter_mut().enumerate().skip(link.joint.v_start).take(link.joint.kind.nv()) {
                *slot = prev;
                prev = Some(k);
            }
            last[i] = prev;
        }
        out
    }

    /// The joint (link index) whose joint name is `name`.
    pub fn joint_by_name(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.joint.name == name)
    }
}
