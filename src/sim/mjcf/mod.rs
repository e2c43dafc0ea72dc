//! A loader for the subset of MuJoCo's MJCF that our models use, producing a [`Model`].
//!
//! # The subset
//! - `<compiler>`: `angle` (degree, MuJoCo's default, or radian), `eulerseq` (default `xyz`),
//!   `inertiafromgeom` (auto, true, false), `autolimits` (default true), `settotalmass`,
//!   `inertiagrouprange`, `coordinate="local"`. Attributes that would change the physics in ways
//!   not supported here (`coordinate="global"`, `balanceinertia`, `boundmass`, `boundinertia`,
//!   `discardvisual`, `alignfree`) are errors.
//! - `<option>` and `<flag>`: every attribute has its effect or is refused (module `option`):
//!   `gravity` (default (0, 0, −9.81) m/s²), `timestep`, `density`/`viscosity`/`wind` (fluid
//!   forces, `sim::fluid`), `integrator` (refused for simulation unless Euler, see [`Purpose`]).
//! - `<default>` classes, nested, selected by `class` and by a body's `childclass`, for joints,
//!   geoms and actuators.
//! - `<worldbody>` and nested `<body>` with `pos` and one orientation (`quat` w x y z,
//!   `axisangle`, `euler`, `xyaxes`, `zaxis`). A body without joints on the world is static;
//!   one without joints on a moving body is welded to it (a [`JointType::Fixed`] link).
//! - `<joint>` (free, ball, hinge, slide: `pos`, `axis`, `range`, `limited`, `stiffness`,
//!   `damping`, `armature`, `ref`, `springref`) and `<freejoint/>`. As in MuJoCo, q = `ref` is
//!   the pose the file gives (`qpos0`; the joint's motion q − ref is folded into `x_pj`), and
//!   springs pull toward `springref`. A free joint's `pos` is ignored, as in MuJoCo. Limited
//!   ball joints are not supported.
//! - `<geom>`: sphere, capsule and cylinder (`size` with `fromto`, or with `pos`/orientation and
//!   a half-length), box, ellipsoid, mesh (`mesh`); `density` (default 1000 kg/m³) or `mass`;
//!   `group`. Planes only on static bodies. Mass and inertia follow MuJoCo's compiler exactly
//!   (modules `inertia` and `mesh`). Cylinders, ellipsoids and meshes have no
//!   [`crate::sim::model::ShapeKind`], so they add inertia but no shape.
//! - `<asset><mesh>` (module `mesh`): binary or ASCII STL, OBJ, or inline `vertex`/`face`, with
//!   `scale`, `refpos`, `refquat`, `inertia` (legacy, exact, shell), found through
//!   `<compiler meshdir assetdir strippath>` from the main file's folder. The other assets
//!   (textures, materials, …) are skipped.
//! - `<inertial>` (`pos`, orientation, `mass`, `diaginertia` or `fullinertia`), used unless
//!   `inertiafromgeom="true"` (an inertial that is discarded is not read), checked as MuJoCo's
//!   compiler does (positive eigenvalues, triangle inequality); every moving body, with the
//!   bodies welded to it, must have mass and principal moments of at least mjMINVAL.
//! - `<tendon>` (module `tendon`): `<fixed>` over hinges and slides, and `<spatial>` through
//!   two or more `<site>`s (no wrapping: `<geom>` and `<pulley>` in a path are refused), with
//!   `stiffness`, `damping`, `springlength` (unset or −1: the length at `qpos_spring`, as
//!   MuJoCo's `setSpring`), `range`, `limited` (`sim::tendon`).
//! - `<actuator>`: `<motor joint gear>` or `<motor tendon gear>` (the force gear·u pulls the
//!   tendon, reaching the joints through its moment arms ∂L/∂q), and `<general>` with the motor's gain and
//!   bias (the gain `gainprm[0]` is folded into the gear); only the first gear entry acts.
//!   Control ranges are ignored (the tasks clip their actions).
//! - Other attributes (friction, solref, margin, rgba, ctrlrange, …) are ignored, and an
//!   unknown attribute is not an error; those that would change the dynamics in ways the model
//!   cannot hold are errors when non-zero: body `gravcomp`, joint `frictionloss` and
//!   `springdamper`, geom `shellinertia="true"`.
//! - Named sites are read only where a spatial tendon uses them (`pos`, in the frame of the
//!   link their body moves with, or of the world for a static body; names must be unique).
//! - Cameras, lights, the other sites, and the top-level `size`, `visual`, `asset`, `statistic`,
//!   `custom`, `contact`, `sensor`, `keyframe`, `extension` sections are ignored. Anything else
//!   (`equality`, `frame`, hfields, …) is an error.
//!
//! # Mapping to the model
//! A body with joints j₁ … jₙ (MJCF order) becomes n links, as [`crate::sim::model`] says: link
//! k's frame has the body's axes and sits at the anchor aₖ; the first link's `x_pj` is the body
//! pose in the parent link frame followed by a translation to a₁, the next ones are translations
//! aₖ − aₖ₋₁; the body's mass, inertia and shapes go to the last link, shifted by −aₙ, and the
//! other links are massless. This reproduces MuJoCo's kinematics, in which each joint moves
//! the body frame about its anchor in the order written. Free joints: `x_pj` is the identity and
//! `qpos0` holds the body pose (`pos`, `quat` w x y z).
//!
//! The ground is off in a loaded model: `contacts` is empty, and the contact and limit penalty
//! parameters (not MJCF's) are 0. A task that wants the ground derives the points from the
//! shapes with the contact module's rule (dflex's `Model.collide`: sphere centres, capsule end
//! points, box corners) and sets the parameters.
//!
//! Errors name the source (the included file, for text from an `<include>`), the line and
//! column, and the reason; no input panics.

mod attrs;
mod builtin;
mod error;
mod geom;
mod include;
pub(crate) mod inertia;
mod joint;
mod mesh;
mod option;
mod orientation;
mod tendon;

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use roxmltree::Node;

pub use builtin::BuiltinModel;
pub use error::{MjcfError, MjcfErrorKind};
pub use option::Integrator;

use self::attrs::{Defaults, Element, Reader, Source, ACTUATOR_TAGS, MAIN_CLASS};
use self::geom::parse_geom;
use self::inertia::{combine, MassPart};
use self::joint::{parse_joint, JointSpec};
use self::mesh::{read_meshes, MeshDirs, MeshMass};
use self::option::{read_option, Options};
use self::orientation::{orientation, AngleConvention};
use self::tendon::{parse_tendons, SiteRef};
use crate::sim::fluid::MJ_MINVAL;
use crate::sim::tendon::TendonPath;
use crate::spatial::skew;
use crate::sim::model::{
    Actuator, BodyInertia, ContactParams, Joint, JointType, Link, Model, Shape,
};

/// What a loaded model is for, which decides whether `<option integrator>` may name an
/// integrator other than ours.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// Stepping it with the simulator (semi-implicit Euler): any other integrator is refused.
    Simulation,
    /// Evaluating its continuous-time dynamics only (mass matrix, bias and passive forces, q̈,
    /// as `shac probe dynamics` does), which no integrator changes: every integrator is
    /// accepted.
    Dynamics,
}

/// Loads a model from MJCF text for simulation. `source_name` is used in error messages only
/// (a file name, or a description such as "built-in hopper").
pub fn load_str(xml: &str, source_name: &str) -> Result<Model, MjcfError> {
    load_str_for(xml, source_name, Purpose::Simulation)
}

/// Loads a model from MJCF text for `purpose`. `<include>` needs a file to be relative to, so
/// it is an error here ([`load_file`] expands it).
pub fn load_str_for(xml: &str, source_name: &str, purpose: Purpose) -> Result<Model, MjcfError> {
    load_expanded(xml, source_name, None, None, purpose)
}

/// Loads MJCF text whose includes, if it came from a file, are expanded (`map`: where each
/// byte came from; `model_dir`: the main file's folder, where mesh files are looked up).
fn load_expanded(
    xml: &str,
    source_name: &str,
    map: Option<&include::SourceMap>,
    model_dir: Option<&Path>,
    purpose: Purpose,
) -> Result<Model, MjcfError> {
    let doc = include::parse(xml, source_name)?;
    let src = Source {
        name: source_name,
        doc: &doc,
        map,
    };
    if let Some(node) = doc.descendants().find(|n| n.has_tag_name("include")) {
        return Err(src.error_node(
            node,
            MjcfErrorKind::Unsupported("<include> in a model given as text (load it from its file: paths are relative to the including file)".into()),
        ));
    }
    let root = doc.root_element();
    if !root.has_tag_name("mujoco") {
        return Err(src.error_node(
            root,
            MjcfErrorKind::NotMujoco(root.tag_name().name().to_string()),
        ));
    }
    let reader = Reader {
        src,
        defaults: Defaults::collect(&src, root)?,
    };
    let mut builder = Builder::new(reader, root, model_dir)?;
    if let (Purpose::Simulation, Some(pos)) = (purpose, builder.options.foreign_integrator) {
        return Err(builder.reader.src.error_at(
            pos,
            MjcfErrorKind::Unsupported(format!(
                "integrator {:?}: the simulator steps with semi-implicit Euler (\"Euler\"); \
                 `shac probe dynamics` accepts the model, as no integrator changes the dynamics",
                builder.options.integrator
            )),
        ));
    }
    for section in root.children().filter(Node::is_element) {
        match section.tag_name().name() {
            "worldbody" => builder.world(section)?,
            "actuator" | "compiler" | "option" | "default" | "size" | "visual" | "asset"
            | "statistic" | "custom" | "contact" | "sensor" | "keyframe" | "extension"
            | "tendon" => {}
            other => {
                return Err(unsupported_element(
                    &builder.reader.src,
                    section,
                    other,
                    "mujoco",
                ))
            }
        }
    }
    for section in root.children().filter(|n| n.has_tag_name("tendon")) {
        let tendons = parse_tendons(&builder.reader, section, &builder.links, &builder.sites, builder.compiler.autolimits)?;
        for t in tendons {
            if t.default_springlength {
                builder.default_springlength.push(builder.tendons.len());
            }
            builder.tendons.push(t.tendon);
        }
    }
    for section in root.children().filter(|n| n.has_tag_name("actuator")) {
        builder.actuators(section)?;
    }
    builder.finish(root)
}

/// Loads a model from an MJCF file for simulation; errors name the path.
pub fn load_file(path: impl AsRef<Path>) -> Result<Model, MjcfError> {
    load_file_for(path, Purpose::Simulation)
}

/// Loads a model from an MJCF file to evaluate its dynamics ([`Purpose::Dynamics`]).
pub fn load_file_for_dynamics(path: impl AsRef<Path>) -> Result<Model, MjcfError> {
    load_file_for(path, Purpose::Dynamics)
}

/// Loads a model from an MJCF file for `purpose`; errors name the path.
pub fn load_file_for(path: impl AsRef<Path>, purpose: Purpose) -> Result<Model, MjcfError> {
    let path = path.as_ref();
    let (text, map) = include::expand_file(path)?;
    let dir = path.parent().map(|d| if d.as_os_str().is_empty() { Path::new(".") } else { d });
    load_expanded(&text, &path.display().to_string(), Some(&map), dir, purpose)
}

fn unsupported_element(src: &Source, node: Node, element: &str, parent: &str) -> MjcfError {
    src.error_node(
        node,
        MjcfErrorKind::UnsupportedElement {
            element: element.into(),
            parent: parent.into(),
        },
    )
}

/// Where the inertia of a body comes from (`<compiler inertiafromgeom>`).
#[derive(Clone, Copy, PartialEq)]
enum InertiaSource {
    /// Always the `<inertial>` element (none: massless).
    Inertial,
    /// Always the geoms; `<inertial>` is discarded.
    Geoms,
    /// `<inertial>` when present, else the geoms (MuJoCo's default).
    Auto,
}

/// The `<compiler>` settings the loader uses.
struct Compiler {
    angles: AngleConvention,
    inertia: InertiaSource,
    autolimits: bool,
    settotalmass: Option<f64>,
    inertia_groups: (f64, f64),
    /// Where mesh files are (`meshdir`, `assetdir`, `strippath`).
    mesh_dirs: MeshDirs,
}

/// The model under construction.
struct Builder<'a, 'input> {
    reader: Reader<'a, 'input>,
    compiler: Compiler,
    options: Options,
    links: Vec<Link>,
    tendons: Vec<crate::sim::tendon::Tendon>,
    /// The tendons whose spring length is MuJoCo's default, the length at `qpos_spring`.
    default_springlength: Vec<usize>,
    /// The named sites, for spatial tendons.
    sites: HashMap<String, SiteRef<'a, 'input>>,
    /// The MJCF body element of each link (for error positions).
    link_nodes: Vec<Node<'a, 'input>>,
    /// Whether each link is the last of a body with joints (the one holding its mass).
    jointed_body_last: Vec<bool>,
    qpos0: Vec<f64>,
    nv: usize,
    actuators: Vec<Actuator>,
    /// Mass of the static bodies (not links), which `settotalmass` counts as MuJoCo does.
    static_mass: f64,
    /// The `<mesh>` assets by name (mass per unit density).
    meshes: HashMap<String, MeshMass>,
}

/// What a body holds, read before its links are made.
struct BodyContents<'a, 'input> {
    joints: Vec<JointSpec>,
    parts: Vec<MassPart>,
    shapes: Vec<Shape>,
    inertial: Option<Node<'a, 'input>>,
    /// A plane geom, if any (an error on a moving body).
    plane: Option<Node<'a, 'input>>,
}

/// What a body needs from its parent: the link it hangs from (`None`: the world), the parent
/// body's frame in that link's frame, and the inherited default class.
struct Parent<'a> {
    link: Option<usize>,
    frame: Isometry3<f64>,
    childclass: &'a str,
    /// Whether the parent is `<worldbody>` itself (free joints are allowed only there).
    is_world: bool,
    /// Nesting depth of the parent (0 for `<worldbody>`).
    depth: usize,
}

/// The deepest body nesting accepted (real models nest fewer than 30 deep); deeper trees are
/// refused rather than risk the recursion exhausting the stack.
const MAX_BODY_DEPTH: usize = 256;

impl<'a, 'input> Builder<'a, 'input> {
    fn new(reader: Reader<'a, 'input>, root: Node<'a, 'input>, model_dir: Option<&Path>) -> Result<Self, MjcfError> {
        let mut compiler = Compiler {
            angles: AngleConvention::default(),
            inertia: InertiaSource::Auto,
            autolimits: true,
            settotalmass: None,
            inertia_groups: (0.0, 5.0),
            mesh_dirs: MeshDirs { model_dir: model_dir.map(Path::to_path_buf), meshdir: String::new(), strippath: false },
        };
        let mut options = Options::default();
        for node in root.children().filter(Node::is_element) {
            match node.tag_name().name() {
                "compiler" => {
                    let el = reader.element(node, &[], MAIN_CLASS)?;
                    read_compiler(&reader, &el, &mut compiler)?
                }
                "option" => read_option(&reader, node, &mut options)?,
                _ => {}
            }
        }
        let meshes = read_meshes(&reader, root, &compiler.mesh_dirs)?;
        Ok(Builder {
            reader,
            compiler,
            options,
            links: Vec::new(),
            tendons: Vec::new(),
            default_springlength: Vec::new(),
            sites: HashMap::new(),
            link_nodes: Vec::new(),
            jointed_body_last: Vec::new(),
            qpos0: Vec::new(),
            nv: 0,
            actuators: Vec::new(),
            static_mass: 0.0,
            meshes,
        })
    }

    /// `<worldbody>`: static geoms are checked and dropped; bodies are walked.
    fn world(&mut self, node: Node<'a, 'input>) -> Result<(), MjcfError> {
        let parent = Parent {
            link: None,
            frame: Isometry3::identity(),
            childclass: MAIN_CLASS,
            is_world: true,
            depth: 0,
        };
        for child in node.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "body" => self.body(child, &parent)?,
                "geom" => {
                    let el = self.reader.element(child, &["geom"], MAIN_CLASS)?;
                    parse_geom(&self.reader, &el, &self.compiler.angles, &self.meshes)?;
                }
                "joint" | "freejoint" => {
                    return Err(self
                        .reader
                        .src
                        .error_node(child, MjcfErrorKind::JointOnWorld))
                }
                "site" => self.site(child, &parent)?,
                "camera" | "light" => {}
                other => {
                    return Err(unsupported_element(
                        &self.reader.src,
                        child,
                        other,
                        "worldbody",
                    ))
                }
            }
        }
        Ok(())
    }

    /// One `<body>` and, recursively, its children.
    fn body(&mut self, node: Node<'a, 'input>, parent: &Parent<'a>) -> Result<(), MjcfError> {
        let reader = &self.reader;
        if parent.depth >= MAX_BODY_DEPTH {
            return Err(reader.src.error_node(
                node,
                MjcfErrorKind::Unsupported(format!(
                    "bodies nested more than {MAX_BODY_DEPTH} deep"
                )),
            ));
        }
        let childclass = match node.attribute_node("childclass") {
            Some(a) => {
                reader
                    .defaults
                    .check_class(&reader.src, a.value(), a.range_value().start)?;
                a.value()
            }
            None => parent.childclass,
        };
        let el = reader.element(node, &[], childclass)?;
        if let Some(raw) = reader.own(&el, "mocap").filter(|r| r.value == "true") {
            return Err(reader.error(&raw, MjcfErrorKind::Unsupported("mocap=\"true\"".into())));
        }
        reader.reject_nonzero(&el, "gravcomp")?;
        let name = reader
            .own(&el, "name")
            .map_or(String::new(), |r| r.value.to_string());
        let pos = reader
            .array::<3>(&el, "pos")?
            .map_or(Vector3::zeros(), Vector3::from);
        let rot = orientation(reader, &el, &self.compiler.angles)?;
        // The body frame in the parent link's frame (or in the world).
        let frame = parent.frame * Isometry3::from_parts(Translation3::from(pos), rot);

        let contents = self.body_contents(node, childclass, parent.is_world)?;
        let moving = parent.link.is_some() || !contents.joints.is_empty();
        if let (true, Some(plane)) = (moving, contents.plane) {
            return Err(self.reader.src.error_node(
                plane,
                MjcfErrorKind::Invalid("a plane geom can only be on a static body".into()),
            ));
        }
        let inertia = match (self.compiler.inertia, contents.inertial) {
            (InertiaSource::Geoms, _) | (InertiaSource::Auto, None) => combine(&contents.parts),
            (_, Some(inode)) => read_inertial(&self.reader, inode, &self.compiler.angles)?,
            (InertiaSource::Inertial, None) => combine(&[]),
        };
        let finite = inertia.mass.is_finite()
            && inertia.com.iter().all(|x| x.is_finite())
            && inertia.inertia.iter().all(|x| x.is_finite())
            && frame.to_homogeneous().iter().all(|x| x.is_finite());
        if !finite {
            return Err(self.reader.src.error_node(
                node,
                MjcfErrorKind::Invalid("the body's pose or mass properties overflow".into()),
            ));
        }
        let child_parent = if moving {
            let link = self.attach(
                node,
                &name,
                parent.link,
                frame,
                contents.joints,
                inertia,
                contents.shapes,
            );
            Parent {
                link: Some(link.0),
                frame: link.1,
                childclass,
                is_world: false,
                depth: parent.depth + 1,
            }
        } else {
            // A static body is part of the world; only `settotalmass` counts its mass.
            self.static_mass += inertia.mass;
            Parent {
                link: None,
                frame,
                childclass,
                is_world: false,
                depth: parent.depth + 1,
            }
        };
        for child in node.children().filter(|n| n.has_tag_name("site")) {
            self.site(child, &child_parent)?;
        }
        for child in node.children().filter(|n| n.has_tag_name("body")) {
            self.body(child, &child_parent)?;
        }
        Ok(())
    }

    /// Records a named `<site>` of the body whose frame and link `body` gives (read only if a
    /// spatial tendon uses it). Site names are unique, as MuJoCo's compiler requires.
    fn site(&mut self, node: Node<'a, 'input>, body: &Parent<'a>) -> Result<(), MjcfError> {
        let Some(name) = node.attribute("name") else { return Ok(()) };
        if self.sites.contains_key(name) {
            return Err(self.reader.src.error_node(node, MjcfErrorKind::Invalid(format!("two sites are named \"{name}\""))));
        }
        let site = SiteRef { node, class: body.childclass, link: body.link, frame: body.frame };
        self.sites.insert(name.to_string(), site);
        Ok(())
    }

    /// The joints, geoms (mass parts and shapes, in the body frame) and `<inertial>` of a body.
    fn body_contents(
        &self,
        node: Node<'a, 'input>,
        childclass: &'a str,
        on_world: bool,
    ) -> Result<BodyContents<'a, 'input>, MjcfError> {
        let reader = &self.reader;
        let mut c = BodyContents {
            joints: Vec::new(),
            parts: Vec::new(),
            shapes: Vec::new(),
            inertial: None,
            plane: None,
        };
        for child in node.children().filter(Node::is_element) {
            let tag = child.tag_name().name();
            match tag {
                "joint" | "freejoint" => {
                    let jel = reader.element(child, &["joint"], childclass)?;
                    let spec = parse_joint(
                        reader,
                        &jel,
                        tag == "freejoint",
                        &self.compiler.angles,
                        self.compiler.autolimits,
                    )?;
                    let has_free = c.joints.iter().any(|j| j.kind == JointType::Free);
                    if has_free
                        || (spec.kind == JointType::Free && !(c.joints.is_empty() && on_world))
                    {
                        let why = if on_world {
                            "a free joint must be the only joint of its body"
                        } else {
                            "a free joint can only be used on a body directly inside <worldbody>"
                        };
                        return Err(reader
                            .src
                            .error_node(child, MjcfErrorKind::Invalid(why.into())));
                    }
                    c.joints.push(spec);
                }
                "geom" => {
                    let gel = reader.element(child, &["geom"], childclass)?;
                    let geom = parse_geom(reader, &gel, &self.compiler.angles, &self.meshes)?;
                    if geom.is_plane() {
                        c.plane = Some(child);
                    }
                    let (lo, hi) = self.compiler.inertia_groups;
                    if (lo..=hi).contains(&(geom.group as f64)) {
                        c.parts.extend(geom.mass_part());
                    }
                    c.shapes.extend(geom.shape());
                }
                "inertial" => {
                    if c.inertial.is_some() {
                        return Err(reader.src.error_node(
                            child,
                            MjcfErrorKind::Invalid("a body can have only one <inertial>".into()),
                        ));
                    }
                    c.inertial = Some(child);
                }
                "body" | "site" | "camera" | "light" => {}
                other => return Err(unsupported_element(&reader.src, child, other, "body")),
            }
        }
        Ok(c)
    }

    /// Adds the links of a moving body whose frame is `frame` in the frame of link `parent`:
    /// one per joint (a fixed one if it has none), the mass and shapes on the last, shifted
    /// from the body frame to that link's anchor. Returns the last link and the body frame in
    /// its frame.
    #[allow(clippy::too_many_arguments)]
    fn attach(
        &mut self,
        node: Node<'a, 'input>,
        name: &str,
        parent: Option<usize>,
        frame: Isometry3<f64>,
        mut joints: Vec<JointSpec>,
        inertia: BodyInertia,
        shapes: Vec<Shape>,
    ) -> (usize, Isometry3<f64>) {
        let jointed = !joints.is_empty();
        if !jointed {
            joints.push(JointSpec::fixed());
        }
        let last_anchor = joints.last().map_or(Vector3::zeros(), |j| j.anchor);
        let to_last =
            Isometry3::from_parts(Translation3::from(-last_anchor), UnitQuaternion::identity());
        let n = joints.len();
        let mut link_parent = parent;
        let mut previous_anchor: Option<Vector3<f64>> = None;
        let mut body_parts = Some((inertia, shapes));
        for (k, spec) in joints.into_iter().enumerate() {
            let (x_pj, q0) = match (spec.kind, previous_anchor) {
                (JointType::Free, _) => {
                    let (t, q) = (frame.translation.vector, frame.rotation.into_inner());
                    (
                        Isometry3::identity(),
                        vec![t.x, t.y, t.z, q.w, q.i, q.j, q.k],
                    )
                }
                (kind, prev) => {
                    let x_pj = match prev {
                        None => frame * Translation3::from(spec.anchor),
                        Some(prev) => Isometry3::from_parts(
                            Translation3::from(spec.anchor - prev),
                            UnitQuaternion::identity(),
                        ),
                    };
                    // q = ref is the file's pose: the joint moves by q − ref, so X_J(−ref) is
                    // folded into x_pj (a rotation about, or a translation along, the axis
                    // commutes with the joint's own motion).
                    let (x_pj, q0) = match kind {
                        JointType::Ball => (x_pj, vec![1.0, 0.0, 0.0, 0.0]),
                        JointType::Fixed => (x_pj, vec![]),
                        JointType::Revolute => {
                            let axis = nalgebra::Unit::new_normalize(spec.axis);
                            let undo = UnitQuaternion::from_axis_angle(&axis, -spec.reference);
                            (x_pj * undo, vec![spec.reference])
                        }
                        _ => (x_pj * Translation3::from(-spec.reference * spec.axis), vec![spec.reference]),
                    };
                    (x_pj, q0)
                }
            };
            previous_anchor = Some(spec.anchor);
            let last = if k + 1 == n { body_parts.take() } else { None };
            let (link_inertia, link_shapes) = match last {
                Some((inertia, shapes)) => (
                    BodyInertia {
                        com: inertia.com - last_anchor,
                        ..inertia
                    },
                    shapes
                        .into_iter()
                        .map(|s| Shape {
                            kind: s.kind,
                            pose: to_last * s.pose,
                        })
                        .collect(),
                ),
                None => (
                    BodyInertia {
                        mass: 0.0,
                        com: Vector3::zeros(),
                        inertia: Matrix3::zeros(),
                    },
                    Vec::new(),
                ),
            };
            let joint = Joint {
                name: spec.name,
                kind: spec.kind,
                axis: spec.axis,
                q_start: self.qpos0.len(),
                v_start: self.nv,
                stiffness: spec.stiffness,
                damping: spec.damping,
                armature: spec.armature,
                target: spec.springref,
                range: spec.range,
                limit_ke: 0.0,
                limit_kd: 0.0,
            };
            self.qpos0.extend(q0);
            self.nv += spec.kind.nv();
            self.links.push(Link {
                name: name.to_string(),
                parent: link_parent,
                joint,
                x_pj,
                inertia: link_inertia,
                shapes: link_shapes,
            });
            self.link_nodes.push(node);
            self.jointed_body_last.push(jointed && k + 1 == n);
            link_parent = Some(self.links.len() - 1);
        }
        (self.links.len() - 1, to_last)
    }

    /// The motors of one `<actuator>` section, in file order.
    fn actuators(&mut self, section: Node<'a, 'input>) -> Result<(), MjcfError> {
        let reader = &self.reader;
        for node in section.children().filter(Node::is_element) {
            let tag = node.tag_name().name();
            if !ACTUATOR_TAGS.contains(&tag) {
                return Err(unsupported_element(&reader.src, node, tag, "actuator"));
            }
            if tag != "motor" && tag != "general" {
                return Err(reader.src.error_node(
                    node,
                    MjcfErrorKind::Unsupported(format!(
                        "<{tag}> actuators (only motor and general)"
                    )),
                ));
            }
            let el = reader.element(node, ACTUATOR_TAGS, MAIN_CLASS)?;
            let name = reader
                .own(&el, "name")
                .map_or(String::new(), |r| r.value.to_string());
            // The transmission: a hinge or slide joint, or a tendon.
            let (dof, tendon) = match (reader.raw(&el, "joint"), reader.raw(&el, "tendon")) {
                (Some(_), Some(t)) => {
                    return Err(reader.error(&t, MjcfErrorKind::Invalid("an actuator has one transmission: joint or tendon, not both".into())))
                }
                (None, Some(t)) => {
                    let index = self.tendons.iter().position(|x| x.name == t.value).ok_or_else(|| {
                        reader.error(&t, MjcfErrorKind::Invalid(format!("no tendon named \"{}\"", t.value)))
                    })?;
                    let dof = match &self.tendons[index].path {
                        TendonPath::Fixed(joints) => joints.first().ok_or_else(|| {
                            reader.error(&t, MjcfErrorKind::Invalid(format!("tendon \"{}\" has no joints", t.value)))
                        })?.dof,
                        TendonPath::Spatial(_) => 0,
                    };
                    (dof, Some(index))
                }
                (Some(joint), None) => {
                    let link = self.links.iter().position(|l| l.joint.name == joint.value).ok_or_else(|| {
                        reader.error(&joint, MjcfErrorKind::Invalid(format!("no joint named \"{}\"", joint.value)))
                    })?;
                    let kind = self.links[link].joint.kind;
                    if !matches!(kind, JointType::Revolute | JointType::Prismatic) {
                        return Err(reader.error(
                            &joint,
                            MjcfErrorKind::Unsupported(format!("an actuator on a {kind:?} joint (only hinge and slide)")),
                        ));
                    }
                    (self.links[link].joint.v_start, None)
                }
                (None, None) => {
                    return Err(match ["site", "body", "jointinparent", "cranksite"].iter().find(|t| reader.raw(&el, t).is_some()) {
                        Some(t) => reader.src.error_node(
                            node,
                            MjcfErrorKind::Unsupported(format!("actuator transmission \"{t}\" (only joint and tendon)")),
                        ),
                        None => reader.missing(&el, "joint"),
                    })
                }
            };
            let mut gear = match reader.raw(&el, "gear") {
                Some(raw) => reader.numbers(&raw, 1, 6)?[0],
                None => 1.0,
            };
            if tag == "general" {
                // A general actuator acts like a motor only with no activation dynamics, a fixed
                // gain and no bias; its force is gainprm[0]·gear·u.
                for (attribute, motor_value) in [
                    ("dyntype", "none"),
                    ("gaintype", "fixed"),
                    ("biastype", "none"),
                ] {
                    if let Some(raw) = reader
                        .raw(&el, attribute)
                        .filter(|r| r.value != motor_value)
                    {
                        return Err(reader.error(
                            &raw,
                            MjcfErrorKind::Unsupported(format!(
                                "{attribute}=\"{}\" (only {motor_value})",
                                raw.value
                            )),
                        ));
                    }
                }
                if let Some(raw) = reader.raw(&el, "gainprm") {
                    gear *= reader.numbers(&raw, 1, 10)?[0];
                }
            }
            self.actuators.push(Actuator { name, dof, gear, tendon });
        }
        Ok(())
    }

    /// MuJoCo's compiler check "mass and inertia of moving bodies must be larger than
    /// mjMINVAL": every body with joints, together with the bodies welded to it (no joints of
    /// their own, recursively), must have a mass and principal moments about its centre of mass
    /// of at least `mjMINVAL` = 1e-15 (else the mass matrix is singular).
    fn check_moving_bodies(&self) -> Result<(), MjcfError> {
        let n = self.links.len();
        // Composite of each link with its welded descendants: mass, first moment, and the
        // second moment about the link origin, all in the link frame.
        let mut composite: Vec<(f64, Vector3<f64>, Matrix3<f64>)> = self
            .links
            .iter()
            .map(|l| {
                let i = &l.inertia;
                let c = i.com;
                let origin = i.inertia + i.mass * (c.norm_squared() * Matrix3::identity() - c * c.transpose());
                (i.mass, i.mass * c, origin)
            })
            .collect();
        for k in (0..n).rev() {
            let link = &self.links[k];
            if let (JointType::Fixed, Some(p)) = (link.joint.kind, link.parent) {
                let (m, h, i) = composite[k];
                let (r, t) = (link.x_pj.rotation.to_rotation_matrix().into_inner(), link.x_pj.translation.vector);
                // Carry (m, h, I_origin) from link k's frame to its parent's: rotate, then shift.
                let (h_r, i_r) = (r * h, r * i * r.transpose());
                let shifted = i_r + m * (t.norm_squared() * Matrix3::identity() - t * t.transpose())
                    - (skew(&t) * skew(&h_r) + skew(&h_r) * skew(&t));
                let entry = &mut composite[p];
                entry.0 += m;
                entry.1 += h_r + m * t;
                entry.2 += shifted;
            }
        }
        for (k, link) in self.links.iter().enumerate() {
            if !self.jointed_body_last[k] {
                continue;
            }
            let (m, h, i) = composite[k];
            let small = if m < MJ_MINVAL {
                true
            } else {
                let c = h / m;
                let about_com = i - m * (c.norm_squared() * Matrix3::identity() - c * c.transpose());
                nalgebra::SymmetricEigen::new(about_com).eigenvalues.iter().any(|&x| x < MJ_MINVAL)
            };
            if small {
                return Err(self.reader.src.error_node(
                    self.link_nodes[k],
                    MjcfErrorKind::Invalid(format!(
                        "body \"{}\" moves but its mass ({m:e} kg) or a principal moment of inertia, with the \
                         bodies welded to it, is below mjMINVAL = 1e-15 (MuJoCo refuses it too; the mass \
                         matrix would be singular)",
                        link.name
                    )),
                ));
            }
        }
        Ok(())
    }

    fn finish(mut self, root: Node) -> Result<Model, MjcfError> {
        let src = self.reader.src;
        for (i, link) in self.links.iter().enumerate() {
            if !link.joint.name.is_empty()
                && self.links[..i]
                    .iter()
                    .any(|l| l.joint.name == link.joint.name)
            {
                return Err(src.error_node(
                    self.link_nodes[i],
                    MjcfErrorKind::Invalid(format!("two joints are named \"{}\"", link.joint.name)),
                ));
            }
        }
        self.check_moving_bodies()?;
        if let Some(target) = self.compiler.settotalmass.filter(|&m| m > 0.0) {
            let total: f64 =
                self.links.iter().map(|l| l.inertia.mass).sum::<f64>() + self.static_mass;
            if total <= 0.0 {
                return Err(src.error_node(
                    root,
                    MjcfErrorKind::Invalid("settotalmass on a model without mass".into()),
                ));
            }
            let scale = target / total;
            for link in &mut self.links {
                link.inertia.mass *= scale;
                link.inertia.inertia *= scale;
            }
        }
        let o = &self.options;
        for link in &mut self.links {
            let j = &mut link.joint;
            j.stiffness *= if o.no_springs { 0.0 } else { 1.0 };
            j.damping *= if o.no_dampers { 0.0 } else { 1.0 };
            j.range = j.range.filter(|_| !o.no_limits);
        }
        for t in &mut self.tendons {
            t.stiffness *= if o.no_springs { 0.0 } else { 1.0 };
            t.damping *= if o.no_dampers { 0.0 } else { 1.0 };
            t.range = t.range.filter(|_| !o.no_limits);
        }
        let default_springlength = std::mem::take(&mut self.default_springlength);
        let mut model = Model {
            nq: self.qpos0.len(),
            nv: self.nv,
            links: self.links,
            gravity: o.gravity,
            contacts: Vec::new(),
            contact: ContactParams {
                ke: 0.0,
                kd: 0.0,
                kf: 0.0,
                mu: 0.0,
            },
            actuators: self.actuators,
            muscles: Vec::new(),
            tendons: self.tendons,
            medium: crate::sim::fluid::Medium {
                density: o.density,
                viscosity: o.viscosity,
                wind: o.wind,
            },
            timestep: o.timestep,
            qpos0: self.qpos0,
        };
        set_default_springlengths(&mut model, &default_springlength);
        Ok(model)
    }
}

/// MuJoCo's default spring length (`setSpring` in engine_setconst.c): each tendon of `which`
/// gets the dead band [L, L] with L its length at `qpos_spring`, the configuration with every
/// hinge and slide at its `springref` and ball and free joints at `qpos0`.
fn set_default_springlengths(model: &mut Model, which: &[usize]) {
    if which.is_empty() {
        return;
    }
    let mut qpos_spring = model.qpos0.clone();
    for link in &model.links {
        if matches!(link.joint.kind, JointType::Revolute | JointType::Prismatic) {
            qpos_spring[link.joint.q_start] = link.joint.target;
        }
    }
    let mut kin = crate::sim::kinematics::Kinematics::<f64>::new(model);
    crate::sim::kinematics::forward_kinematics(model, &qpos_spring, &mut kin).expect("qpos_spring has the model's length");
    for &t in which {
        let length = model.tendons[t].length(&qpos_spring, &kin.pose);
        model.tendons[t].lengthspring = (length, length);
    }
}

/// `<compiler>`: updates `compiler` with the attributes this element sets.
fn read_compiler<'a>(
    reader: &Reader<'a, '_>,
    el: &Element<'a, '_>,
    compiler: &mut Compiler,
) -> Result<(), MjcfError> {
    match reader.keyword(el, "angle", &["radian", "degree"], 2)? {
        0 => compiler.angles.to_radians = 1.0,
        1 => compiler.angles.to_radians = std::f64::consts::PI / 180.0,
        _ => {}
    }
    if let Some(raw) = reader.raw(el, "eulerseq") {
        let b = raw.value.as_bytes();
        if b.len() != 3 || !b.iter().all(|c| b"xyzXYZ".contains(c)) {
            return Err(reader.error(
                &raw,
                MjcfErrorKind::BadKeyword {
                    attribute: "eulerseq".into(),
                    value: raw.value.into(),
                    expected: "three letters from xyzXYZ".into(),
                },
            ));
        }
        compiler.angles.eulerseq = [b[0], b[1], b[2]];
    }
    match reader.keyword(el, "inertiafromgeom", &["false", "true", "auto"], 3)? {
        0 => compiler.inertia = InertiaSource::Inertial,
        1 => compiler.inertia = InertiaSource::Geoms,
        2 => compiler.inertia = InertiaSource::Auto,
        _ => {}
    }
    compiler.autolimits = reader.boolean(el, "autolimits", compiler.autolimits)?;
    if let Some(raw) = reader.raw(el, "settotalmass") {
        compiler.settotalmass = Some(reader.numbers(&raw, 1, 1)?[0]);
    }
    if let Some(raw) = reader.raw(el, "inertiagrouprange") {
        let g = reader.numbers(&raw, 2, 2)?;
        compiler.inertia_groups = (g[0], g[1]);
    }
    // meshdir takes precedence over assetdir (MJCF reference, compiler/assetdir).
    if let Some(dir) = reader.raw(el, "meshdir").or(reader.raw(el, "assetdir")) {
        compiler.mesh_dirs.meshdir = dir.value.to_string();
    }
    compiler.mesh_dirs.strippath = reader.boolean(el, "strippath", compiler.mesh_dirs.strippath)?;
    if reader.keyword(el, "coordinate", &["local", "global"], 0)? == 1 {
        return Err(reader.src.error_node(
            el.node,
            MjcfErrorKind::Unsupported("coordinate=\"global\"".into()),
        ));
    }
    for flag in ["balanceinertia", "discardvisual", "alignfree"] {
        if reader.boolean(el, flag, false)? {
            return Err(reader.src.error_node(
                el.node,
                MjcfErrorKind::Unsupported(format!("{flag}=\"true\"")),
            ));
        }
    }
    for bound in ["boundmass", "boundinertia"] {
        if reader.number(el, bound, 0.0)? > 0.0 {
            return Err(reader
                .src
                .error_node(el.node, MjcfErrorKind::Unsupported(format!("{bound} > 0"))));
        }
    }
    Ok(())
}

/// MuJoCo's compiler checks on an `<inertial>` tensor (user_objects.cc, `mjCBody`/`mjCInertial`):
/// positive eigenvalues (for `fullinertia`), and the triangle inequality A + B ≥ C on the
/// principal moments, without which no rigid mass distribution has them.
fn check_principal_moments(reader: &Reader, node: Node, inertia: &Matrix3<f64>) -> Result<(), MjcfError> {
    let body = node.parent_element().and_then(|b| b.attribute("name")).unwrap_or("");
    let e = nalgebra::SymmetricEigen::new(*inertia).eigenvalues;
    if e.iter().any(|&x| x <= 0.0) && e.iter().any(|&x| x != 0.0) && node.has_attribute("fullinertia") {
        return Err(reader.src.error_node(
            node,
            MjcfErrorKind::Invalid(format!(
                "body \"{body}\": fullinertia must have positive eigenvalues (they are {:.6e}, {:.6e}, {:.6e})",
                e[0], e[1], e[2]
            )),
        ));
    }
    for (a, b, c) in [(0, 1, 2), (0, 2, 1), (1, 2, 0)] {
        if e[a] + e[b] < e[c] {
            return Err(reader.src.error_node(
                node,
                MjcfErrorKind::Invalid(format!(
                    "body \"{body}\": the principal moments {:.6e}, {:.6e}, {:.6e} violate the triangle \
                     inequality A + B >= C (no mass distribution has them)",
                    e[0], e[1], e[2]
                )),
            ));
        }
    }
    Ok(())
}

/// `<inertial>`: mass, centre and tensor in the body frame. `fullinertia` is (Ixx Iyy Izz Ixy
/// Ixz Iyz) in the body axes and excludes an orientation; `diaginertia` gives principal moments
/// along the inertial frame's axes.
fn read_inertial<'a>(
    reader: &Reader<'a, '_>,
    node: Node<'a, '_>,
    angles: &AngleConvention,
) -> Result<BodyInertia, MjcfError> {
    let el = reader.element(node, &[], MAIN_CLASS)?;
    let com = Vector3::from(
        reader
            .array::<3>(&el, "pos")?
            .ok_or_else(|| reader.missing(&el, "pos"))?,
    );
    if reader.raw(&el, "mass").is_none() {
        return Err(reader.missing(&el, "mass"));
    }
    let mass = reader.nonnegative(&el, "mass", 0.0)?;
    let rot = orientation(reader, &el, angles)?;
    let inertia = match (
        reader.array::<3>(&el, "diaginertia")?,
        reader.array::<6>(&el, "fullinertia")?,
    ) {
        (Some(d), None) => {
            if d.iter().any(|&x| x < 0.0) {
                let raw = reader
                    .raw(&el, "diaginertia")
                    .expect("diaginertia was read above");
                return Err(reader.error(
                    &raw,
                    MjcfErrorKind::BadNumber {
                        attribute: "diaginertia".into(),
                        value: raw.value.into(),
                        expected: "must not be negative".into(),
                    },
                ));
            }
            MassPart::from_principal(mass, com, &rot, &Vector3::from(d)).inertia
        }
        (None, Some(f)) => {
            if ["quat", "axisangle", "euler", "xyaxes", "zaxis"]
                .iter()
                .any(|s| reader.own(&el, s).is_some())
            {
                return Err(reader.src.error_node(
                    node,
                    MjcfErrorKind::Invalid("fullinertia excludes an orientation".into()),
                ));
            }
            Matrix3::new(f[0], f[3], f[4], f[3], f[1], f[5], f[4], f[5], f[2])
        }
        (Some(_), Some(_)) => {
            return Err(reader.src.error_node(
                node,
                MjcfErrorKind::Invalid("diaginertia and fullinertia are exclusive".into()),
            ))
        }
        (None, None) => return Err(reader.missing(&el, "diaginertia")),
    };
    check_principal_moments(reader, node, &inertia)?;
    Ok(BodyInertia { mass, com, inertia })
}

#[cfg(test)]
mod tests;
