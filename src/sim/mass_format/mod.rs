//! The MASS (SNU "Scalable Muscle-actuated human Simulation") model format → [`Model`]
//! (as DiffRL's `utils/load_utils.py` reads it, class `Skeleton`, for `envs/snu_humanoid.py`;
//! the muscles as dflex's `ModelBuilder.add_muscle` takes them).
//!
//! Two files describe a character:
//! - the **skeleton** (`human.xml`): `<Node name parent>` per body, with a `<Body type="Box"
//!   mass size>` and a `<Joint type [axis lower upper]>`, each with a `<Transformation linear
//!   translation>` giving its frame in skeleton space at rest (`linear` row by row);
//! - the **muscles** (`muscle284.xml`): `<Unit name f0 lm lt pen_angle lmax>` with
//!   `<Waypoint body p>`s, p in skeleton space at rest.
//!
//! **Conventions** (worked out from the files and the reference loader):
//! - each body becomes one link whose frame is its **joint frame** J; the link's `x_pj` is
//!   J_parent⁻¹·J (a root's free joint has `x_pj` = identity and its pose J in `qpos0`; a root
//!   with another joint has `x_pj` = J);
//! - the body box sits at J⁻¹·B in the link frame (B the body frame); its mass is the XML mass
//!   (the reference's density mass/(x·y·z) times the box volume), its inertia the uniform box's;
//! - revolute/prismatic axes are in the joint frame; ball `lower`/`upper` are ignored (as in the
//!   reference), revolute ranges are `lower`/`upper` when given, else unlimited (the reference's
//!   ±1000 rad);
//! - a waypoint's link-frame position is J⁻¹·p for the joint frame J of its body.
//!
//! **Axes.** MASS skeleton space is y-up with the character facing +z (its left along +x).
//! Our world is z-up (model.rs). Every skeleton-space vector is mapped by the fixed rotation
//! C: (x, y, z)_MASS ↦ (z, x, y)_world (forward → +x, left → +y, up → +z), and every frame
//! (R, t) by (C·R·Cᵀ, C·t), so that link-frame axes are the world's at rest. The reference's
//! start rotation (π/2 about y, which turns the MASS forward +z into +x) is thus already in the
//! model: the pelvis faces +x with the identity orientation. Relative transforms and local
//! coordinates are those of MASS up to the same axis permutation, so the physics is unchanged.
//!
//! **Gains** (as `load_utils.Skeleton` sets them), per link with s = m/15 kg: see [`LinkGains`].
//! Contact points are the box corners (8 per body) with the reference's material
//! ke 5e3, kd 2e3, kf 1e3, μ 0.5; gravity (0, 0, −9.81) m/s².
//!
//! **Body filter** ([`BodyFilter`]): the reference keeps the 11 lower-body nodes (37 kg); a
//! muscle survives only if all its waypoints lie on kept bodies (152 of 284). A kept node whose
//! parent is filtered out is an error. Waypoints on bodies the skeleton lacks are errors.
//!
//! Errors name the source, the line and column, and the reason; no input panics.

mod error;
mod muscles;
mod skeleton;
mod xml;

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};

pub use error::{MassError, MassErrorKind};

use crate::sim::contact::contact_points;
use crate::sim::mjcf::inertia::{combine, MassPart, Solid};
use crate::sim::model::{
    BodyInertia, ContactParams, Joint, JointType, Link, Model, Muscle, Shape, ShapeKind, ViaPoint,
};

/// The reference's lower-body filter (`snu_humanoid.py`'s `filter`): 11 bodies, 37 kg.
pub const LOWER_BODY: [&str; 11] = [
    "Pelvis", "FemurR", "FemurL", "TibiaR", "TibiaL", "TalusR", "TalusL", "FootThumbR",
    "FootThumbL", "FootPinkyR", "FootPinkyL",
];

/// Which skeleton nodes become links.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyFilter {
    /// Only [`LOWER_BODY`] (the reference's choice).
    LowerBody,
    /// Every node.
    Full,
}

impl BodyFilter {
    fn keeps(self, name: &str) -> bool {
        match self {
            BodyFilter::LowerBody => LOWER_BODY.contains(&name),
            BodyFilter::Full => true,
        }
    }
}

/// The reference body mass that scales the gains (kg): the pelvis's.
pub const GAIN_REFERENCE_MASS: f64 = 15.0;

/// A link's joint gains from its body mass m (kg), s = m/[`GAIN_REFERENCE_MASS`]
/// (`load_utils.Skeleton`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkGains {
    /// limit_ke = 1000·s (N·m/rad).
    pub limit_ke: f64,
    /// limit_kd = 10·s (N·m·s/rad); the reference applies it at every instant
    /// (docs/deviations.md, `joint::with_reference_limit_damping`).
    pub limit_kd: f64,
    /// stiffness = 5·√s (N·m/rad), toward 0 (revolute) or the identity (ball).
    pub stiffness: f64,
    /// damping = 2.0 (N·m·s/rad).
    pub damping: f64,
    /// armature = 0.05 (kg·m²).
    pub armature: f64,
}

impl LinkGains {
    /// The gains of a body of mass `mass` (kg).
    pub fn for_mass(mass: f64) -> Self {
        let s = mass / GAIN_REFERENCE_MASS;
        LinkGains {
            limit_ke: 1000.0 * s,
            limit_kd: 10.0 * s,
            stiffness: 5.0 * s.sqrt(),
            damping: 2.0,
            armature: 0.05,
        }
    }
}

/// The reference's ground material for MASS characters (`snu_humanoid.py`: ke 5e3, kd 2e3,
/// kf 1e3, μ 0.5).
pub const CONTACT: ContactParams = ContactParams { ke: 5.0e3, kd: 2.0e3, kf: 1.0e3, mu: 0.5 };

/// C: MASS skeleton space (y-up, facing +z) → our world (z-up, facing +x): (x, y, z) ↦ (z, x, y).
pub fn mass_to_world() -> Matrix3<f64> {
    Matrix3::new(0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
}

/// A skeleton-space frame (R, t) in world axes: (C·R·Cᵀ, C·t).
fn frame_to_world(frame: &Isometry3<f64>) -> Isometry3<f64> {
    let c = mass_to_world();
    let r = c * frame.rotation.to_rotation_matrix().into_inner() * c.transpose();
    let rotation = UnitQuaternion::from_matrix_eps(&r, 1e-14, 0, UnitQuaternion::identity());
    Isometry3::from_parts((c * frame.translation.vector).into(), rotation)
}

/// Loads a skeleton and, optionally, its muscles from text; `*_name` are the names errors carry.
pub fn load_str(
    skeleton_xml: &str,
    skeleton_name: &str,
    muscles: Option<(&str, &str)>,
    filter: BodyFilter,
) -> Result<Model, MassError> {
    let src = xml::Source::parse(skeleton_xml, skeleton_name, "Skeleton")?;
    let nodes = skeleton::read_nodes(&src)?;
    let mut assembly = assemble_skeleton(&src, &nodes, filter)?;
    if let Some((text, name)) = muscles {
        let msrc = xml::Source::parse(text, name, "Muscle")?;
        assembly.model.muscles = assemble_muscles(&msrc, &muscles::read_units(&msrc)?, &assembly)?;
    }
    Ok(assembly.model)
}

/// Loads a skeleton file and, optionally, a muscle file; errors name the paths.
pub fn load_files(
    skeleton: impl AsRef<Path>,
    muscles: Option<&Path>,
    filter: BodyFilter,
) -> Result<Model, MassError> {
    let read = |path: &Path| {
        let name = path.display().to_string();
        std::fs::read_to_string(path).map(|t| (t, name.clone())).map_err(|e| MassError {
            source_name: name,
            line: 0,
            column: 0,
            kind: MassErrorKind::Io(e.to_string()),
        })
    };
    let (skeleton_text, skeleton_name) = read(skeleton.as_ref())?;
    let muscle_file = muscles.map(read).transpose()?;
    load_str(
        &skeleton_text,
        &skeleton_name,
        muscle_file.as_ref().map(|(t, n)| (t.as_str(), n.as_str())),
        filter,
    )
}

/// The SNU files of the reference in `dir`: `human.xml` and `muscle284.xml`.
pub fn load_snu_dir(dir: impl AsRef<Path>, filter: BodyFilter) -> Result<Model, MassError> {
    let dir = dir.as_ref();
    load_files(dir.join("human.xml"), Some(&dir.join("muscle284.xml")), filter)
}

/// The skeleton as links, with what the muscles need: name → (kept link, joint frame in world).
struct Assembly {
    model: Model,
    bodies: HashMap<String, (Option<usize>, Isometry3<f64>)>,
}

fn assemble_skeleton(
    src: &xml::Source,
    nodes: &[skeleton::NodeSpec],
    filter: BodyFilter,
) -> Result<Assembly, MassError> {
    if nodes.is_empty() {
        return Err(src.error_at(src.doc.root_element(), MassErrorKind::EmptySkeleton));
    }
    let c = mass_to_world();
    let mut bodies: HashMap<String, (Option<usize>, Isometry3<f64>)> = HashMap::new();
    let (mut links, mut qpos0, mut nv) = (Vec::new(), Vec::new(), 0);
    for node in nodes {
        let err = |kind| src.error_pos(node.pos, kind);
        if bodies.contains_key(&node.name) {
            return Err(err(MassErrorKind::DuplicateNode(node.name.clone())));
        }
        let joint_frame = frame_to_world(&node.joint_frame);
        let parent = match &node.parent {
            None => None,
            Some(p) => match bodies.get(p) {
                None => {
                    let kind = MassErrorKind::UnknownParent { node: node.name.clone(), parent: p.clone() };
                    return Err(err(kind));
                }
                Some(&(link, frame)) => Some((p, link, frame)),
            },
        };
        if !filter.keeps(&node.name) {
            bodies.insert(node.name.clone(), (None, joint_frame));
            continue;
        }
        let (parent_link, x_pj) = match parent {
            None if node.joint_kind == JointType::Free => (None, Isometry3::identity()),
            None => (None, joint_frame),
            Some(_) if node.joint_kind == JointType::Free => {
                return Err(err(MassErrorKind::FreeJointNotRoot(node.name.clone())))
            }
            Some((p, None, _)) => {
                let kind = MassErrorKind::OrphanedNode { node: node.name.clone(), parent: p.clone() };
                return Err(err(kind));
            }
            Some((_, Some(link), frame)) => (Some(link), frame.inverse() * joint_frame),
        };
        let kind = node.joint_kind;
        let axis = c * node.axis;
        let scalar = matches!(kind, JointType::Revolute | JointType::Prismatic);
        if scalar && axis.norm() == 0.0 {
            return Err(err(MassErrorKind::BadAxis(node.name.clone())));
        }
        let gains = LinkGains::for_mass(node.mass);
        let range = match (scalar, node.lower, node.upper) {
            (true, Some(lo), Some(hi)) => Some((lo, hi)),
            (true, Some(lo), None) => Some((lo, f64::INFINITY)),
            (true, None, Some(hi)) => Some((f64::NEG_INFINITY, hi)),
            _ => None,
        };
        let joint = Joint {
            name: node.name.clone(),
            kind,
            axis: if scalar { axis.normalize() } else { Vector3::x() },
            q_start: qpos0.len(),
            v_start: nv,
            stiffness: gains.stiffness,
            damping: gains.damping,
            armature: gains.armature,
            target: 0.0,
            range,
            limit_ke: gains.limit_ke,
            limit_kd: gains.limit_kd,
        };
        match kind {
            JointType::Free => {
                let (t, r) = (joint_frame.translation.vector, joint_frame.rotation);
                qpos0.extend([t.x, t.y, t.z, r.w, r.i, r.j, r.k]);
            }
            JointType::Ball => qpos0.extend([1.0, 0.0, 0.0, 0.0]),
            JointType::Revolute | JointType::Prismatic => qpos0.push(0.0),
            JointType::Fixed => {}
        }
        nv += kind.nv();
        let shape_pose = joint_frame.inverse() * frame_to_world(&node.body_frame);
        let half_extents = (c * node.size / 2.0).abs();
        let part = MassPart::from_principal(
            node.mass,
            shape_pose.translation.vector,
            &shape_pose.rotation,
            &Solid::Box { half: half_extents }.principal_inertia(node.mass),
        );
        let inertia: BodyInertia = combine(&[part]);
        bodies.insert(node.name.clone(), (Some(links.len()), joint_frame));
        links.push(Link {
            name: node.name.clone(),
            parent: parent_link,
            joint,
            x_pj,
            inertia,
            shapes: vec![Shape { kind: ShapeKind::Box { half_extents }, pose: shape_pose }],
        });
    }
    let model = Model {
        contacts: contact_points(&links),
        nq: qpos0.len(),
        nv,
        links,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        contact: CONTACT,
        actuators: Vec::new(),
        muscles: Vec::new(),
        tendons: Vec::new(),
        medium: Default::default(),
        timestep: None,
        qpos0,
    };
    Ok(Assembly { model, bodies })
}

/// The units whose waypoints all lie on kept bodies, as [`Muscle`]s with link-frame via points.
fn assemble_muscles(
    src: &xml::Source,
    units: &[muscles::UnitSpec],
    assembly: &Assembly,
) -> Result<Vec<Muscle>, MassError> {
    let c = mass_to_world();
    let mut out = Vec::new();
    'units: for unit in units {
        let mut path = Vec::with_capacity(unit.waypoints.len());
        for w in &unit.waypoints {
            let Some(&(link, frame)) = assembly.bodies.get(&w.body) else {
                return Err(src.error_pos(w.pos, MassErrorKind::UnknownBody(w.body.clone())));
            };
            let Some(link) = link else { continue 'units };
            let local = frame.inverse_transform_point(&(c * w.point).into()).coords;
            path.push(ViaPoint { link, local });
        }
        out.push(Muscle {
            name: unit.name.clone(),
            path,
            f0: unit.f0,
            lm: unit.lm,
            lt: unit.lt,
            lmax: unit.lmax,
            pen_angle: unit.pen_angle,
        });
    }
    Ok(out)
}

/// A MASS model shipped with the crate (files under `models/`, embedded in the binary).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuiltinMass {
    /// Our own lower body (`models/snu_lower.xml`, `models/snu_lower_muscles.xml`).
    SnuLower,
}

impl BuiltinMass {
    /// The (skeleton, muscles) file names.
    pub fn file_names(self) -> (&'static str, &'static str) {
        match self {
            BuiltinMass::SnuLower => ("models/snu_lower.xml", "models/snu_lower_muscles.xml"),
        }
    }

    /// The (skeleton, muscles) texts.
    pub fn xml(self) -> (&'static str, &'static str) {
        match self {
            BuiltinMass::SnuLower => (
                include_str!("../../../models/snu_lower.xml"),
                include_str!("../../../models/snu_lower_muscles.xml"),
            ),
        }
    }

    /// The model, all bodies kept.
    pub fn load(self) -> Result<Model, MassError> {
        let ((skeleton, muscles), (sname, mname)) = (self.xml(), self.file_names());
        load_str(skeleton, sname, Some((muscles, mname)), BodyFilter::Full)
    }
}

#[cfg(test)]
mod tests;
