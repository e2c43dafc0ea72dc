//! The MJCF loader: random mutations of valid files never panic, and whatever loads is a
//! well-formed model.

use proptest::prelude::*;
use shac::sim::mjcf::load_str;
use shac::sim::model::Model;
use shac::sim::tendon::TendonPath;

/// A file that exercises every supported feature (ASCII only, so byte edits stay UTF-8).
const FEATURES: &str = r#"<mujoco model="features">
  <compiler angle="degree" eulerseq="zyx" inertiafromgeom="auto" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.002"/>
  <default>
    <joint damping="1" armature="0.01"/>
    <geom density="500"/>
    <default class="leg">
      <joint stiffness="2" range="-30 30"/>
      <geom type="capsule" size="0.05"/>
      <default class="foot"><geom type="box" size="0.1 0.05 0.02"/></default>
    </default>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="10 10 0.1"/>
    <site name="post" pos="0.5 0 2"/>
    <body name="torso" pos="0 0 1" quat="1 0 0 0.1">
      <freejoint name="root"/>
      <geom type="sphere" size="0.2"/>
      <site name="chest" pos="0 0.1 0.15"/>
      <geom type="cylinder" size="0.05 0.1" pos="0.2 0 0" euler="0 90 0"/>
      <body name="thigh" pos="0.1 0 -0.2" childclass="leg">
        <joint name="hip_x" axis="1 0 0"/>
        <joint name="hip_y" axis="0 1 0" pos="0 0 0.05"/>
        <geom fromto="0 0 0 0 0.1 -0.4"/>
        <body name="shin" pos="0 0.1 -0.4" axisangle="1 0 0 10">
          <joint name="knee" type="slide" axis="0 0 1" range="-0.1 0.1"/>
          <geom class="foot" pos="0 0 -0.3" xyaxes="0 1 0 -1 0 0"/>
          <site name="heel" pos="-0.05 0 -0.3"/>
          <body name="toe" pos="0 0 -0.35" zaxis="1 0 1">
            <joint name="toe_ball" type="ball" limited="false"/>
            <inertial pos="0 0 0.01" mass="0.5" fullinertia="0.02 0.02 0.03 0.001 0 0.002"/>
          </body>
        </body>
      </body>
      <body name="arm" pos="-0.1 0 0">
        <joint name="shoulder" axis="0 1 1" range="-90 90"/>
        <geom type="ellipsoid" size="0.1 0.05 0.03" mass="2"/>
        <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.2 0.3" euler="10 20 30"/>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="rope" stiffness="10" damping="1" range="0.5 3">
      <site site="post"/>
      <site site="chest"/>
      <site site="heel"/>
    </spatial>
    <fixed name="link" springlength="0 0.1"><joint joint="hip_x" coef="1"/><joint joint="knee" coef="-2"/></fixed>
  </tendon>
  <actuator>
    <motor joint="hip_x" gear="100"/>
    <general joint="knee" gear="50" gainprm="2"/>
    <motor tendon="rope" gear="20"/>
  </actuator>
</mujoco>
"#;

/// Fragments spliced in anywhere (mostly breaking the XML itself).
const TOKENS: &[&str] = &[
    "<", ">", "/>", "\"", "=", " ", "-", "<!--", "-->", "&amp;", "&bad;", "</body>",
];

/// Attribute values that stress the loader's semantics while the XML stays well formed.
const VALUES: &[&str] = &[
    "",
    "0",
    "-1",
    "1e400",
    "nan",
    "inf",
    "1e308 1e308 1e308",
    "0 0 0",
    "0 0 0 0",
    "1 2",
    "1 2 3 4 5 6 7",
    "x",
    "free",
    "ball",
    "slide",
    "hinge",
    "screw",
    "box",
    "plane",
    "mesh",
    "capsule",
    "true",
    "false",
    "auto",
    "leg",
    "foot",
    "main",
    "none",
    "knee",
    "root",
    "radian",
    "degree",
    "XYZ",
    "xyq",
    "5 -5",
    "post",
    "heel",
    "rope",
    "link",
    "-1 -1",
];

/// Whole elements inserted as a new line (well formed, often misplaced).
const ELEMENTS: &[&str] = &[
    "<joint/>",
    "<joint type=\"ball\"/>",
    "<freejoint/>",
    "<joint type=\"free\"/>",
    "<geom size=\"0.1\"/>",
    "<geom type=\"capsule\" fromto=\"0 0 0 0 0 1\" size=\"0.1\"/>",
    "<inertial pos=\"0 0 0\" mass=\"1\" diaginertia=\"1 1 1\"/>",
    "<body><joint/><geom size=\"1\"/></body>",
    "<body childclass=\"leg\"><joint/></body>",
    "<site/>",
    "<frame/>",
    "<default class=\"x\"/>",
    "<motor joint=\"toe_ball\"/>",
    "<general joint=\"hip_y\" biastype=\"affine\"/>",
    "<compiler angle=\"radian\"/>",
    "<site name=\"chest\"/>",
    "<site site=\"heel\"/>",
    "<geom geom=\"floor\"/>",
    "<pulley divisor=\"2\"/>",
    "<spatial><site site=\"post\"/><site site=\"post\"/></spatial>",
    "<motor tendon=\"link\"/>",
];

/// One edit of the text.
#[derive(Clone, Debug)]
enum Edit {
    /// Delete a span of bytes.
    Delete { at: usize, len: usize },
    /// Insert a raw token.
    Insert { at: usize, token: usize },
    /// Replace the n-th attribute value (modulo their count) with one of `VALUES`.
    Value { nth: usize, value: usize },
    /// Delete the n-th line.
    DeleteLine { nth: usize },
    /// Duplicate the n-th line.
    DuplicateLine { nth: usize },
    /// Insert one of `ELEMENTS` as a new line before the n-th line.
    InsertElement { nth: usize, element: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        1 => (0..FEATURES.len(), 1usize..40).prop_map(|(at, len)| Edit::Delete { at, len }),
        1 => (0..FEATURES.len(), 0..TOKENS.len()).prop_map(|(at, token)| Edit::Insert { at, token }),
        6 => (0usize..1000, 0..VALUES.len()).prop_map(|(nth, value)| Edit::Value { nth, value }),
        2 => (0usize..1000).prop_map(|nth| Edit::DeleteLine { nth }),
        2 => (0usize..1000).prop_map(|nth| Edit::DuplicateLine { nth }),
        3 => (0usize..1000, 0..ELEMENTS.len()).prop_map(|(nth, element)| Edit::InsertElement { nth, element }),
    ]
}

/// Byte ranges of the attribute values (between `="` and the next `"`).
fn value_ranges(s: &str) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = s[from..].find("=\"") {
        let start = from + i + 2;
        let Some(len) = s[start..].find('"') else {
            break;
        };
        out.push(start..start + len);
        from = start + len + 1;
    }
    out
}

/// The index of the n-th line modulo the line count (0 when there are none).
fn nth_line(count: usize) -> impl Fn(usize) -> usize {
    move |nth| nth % count.max(1)
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut s = text.to_string();
    for e in edits {
        let mut lines: Vec<String> = s.lines().map(str::to_string).collect();
        let line = nth_line(lines.len());
        match *e {
            Edit::Delete { at, len } => {
                let at = at.min(s.len());
                let end = (at + len).min(s.len());
                s.replace_range(at..end, "");
            }
            Edit::Insert { at, token } => s.insert_str(at.min(s.len()), TOKENS[token]),
            Edit::Value { nth, value } => {
                let ranges = value_ranges(&s);
                if !ranges.is_empty() {
                    s.replace_range(ranges[nth % ranges.len()].clone(), VALUES[value]);
                }
            }
            Edit::DeleteLine { .. } | Edit::DuplicateLine { .. } if lines.is_empty() => {}
            Edit::DeleteLine { nth } => {
                lines.remove(line(nth));
                s = lines.join("\n");
            }
            Edit::DuplicateLine { nth } => {
                let i = line(nth);
                lines.insert(i, lines[i].clone());
                s = lines.join("\n");
            }
            Edit::InsertElement { nth, element } => {
                lines.insert(line(nth), ELEMENTS[element].to_string());
                s = lines.join("\n");
            }
        }
    }
    s
}

/// The structural invariants every loaded model satisfies.
fn assert_well_formed(m: &Model) -> Result<(), TestCaseError> {
    prop_assert_eq!(m.nq, m.qpos0.len());
    let (mut q, mut v) = (0, 0);
    for (i, l) in m.links.iter().enumerate() {
        prop_assert!(
            l.parent.is_none_or(|p| p < i),
            "parent after child at link {}",
            i
        );
        prop_assert_eq!((l.joint.q_start, l.joint.v_start), (q, v));
        q += l.joint.kind.nq();
        v += l.joint.kind.nv();
        prop_assert!(l.inertia.mass.is_finite() && l.inertia.mass >= 0.0);
        prop_assert!(l
            .inertia
            .inertia
            .iter()
            .chain(l.inertia.com.iter())
            .all(|x| x.is_finite()));
        prop_assert!(l.x_pj.to_homogeneous().iter().all(|x| x.is_finite()));
        prop_assert!((l.joint.axis.norm() - 1.0).abs() < 1e-12);
    }
    prop_assert_eq!((q, v), (m.nq, m.nv));
    for a in &m.actuators {
        // A tendon actuator's dof is unused (0 for a spatial tendon, whose model may have no dofs).
        prop_assert!(a.tendon.map_or(a.dof < m.nv, |t| t < m.tendons.len()));
    }
    for t in &m.tendons {
        match &t.path {
            TendonPath::Fixed(joints) => prop_assert!(joints.iter().all(|j| j.q_index < m.nq && j.dof < m.nv)),
            TendonPath::Spatial(sites) => {
                prop_assert!(sites.len() >= 2);
                prop_assert!(sites.iter().all(|s| s.link.is_none_or(|l| l < m.links.len()) && s.local.iter().all(|x| x.is_finite())));
            }
        }
    }
    Ok(())
}

#[test]
fn the_features_file_loads() {
    let m = load_str(FEATURES, "features").unwrap();
    assert_eq!(m.links.len(), 6);
    assert_eq!((m.nq, m.nv), (7 + 2 + 1 + 4 + 1, 6 + 2 + 1 + 3 + 1));
    assert_eq!(m.actuators.len(), 3);
    assert!(matches!(&m.tendons[0].path, TendonPath::Spatial(sites) if sites.len() == 3));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Up to six random edits of a valid file: the loader returns Ok or Err, never panics, and
    /// an Ok model is well formed.
    #[test]
    fn mutated_files_never_panic(edits in prop::collection::vec(edit(), 1..6)) {
        let text = apply(FEATURES, &edits);
        match load_str(&text, "mutated") {
            Ok(m) => assert_well_formed(&m)?,
            Err(e) => prop_assert!(e.line >= 1 && !e.to_string().is_empty()),
        }
    }
}

use crate::sim_mujoco::{close, fixtures, numbers};

/// Our body masses, centres of mass and inertia tensors agree with MuJoCo's compiler on every
/// fixture (our model files and the random trees).
///
/// Tolerance 1e-9 relative: the formulas are MuJoCo's, so only rounding (≈1e-16) and MuJoCo's
/// principal-axes round trip (its eigen-solver stops at ≈1e-12 relative) separate the two; the
/// 1e-6 floors (kg·m², m) only matter for entries that are zero up to rounding.
#[test]
fn mass_properties_match_mujoco() {
    for (file, fx, model) in fixtures() {
        let what = file.display();
        assert_eq!(model.nq as u64, fx["nq"].as_u64().unwrap(), "{what}: nq");
        assert_eq!(model.nv as u64, fx["nv"].as_u64().unwrap(), "{what}: nv");
        assert_eq!(
            model.gravity.as_slice(),
            numbers(&fx["gravity"]).as_slice(),
            "{what}: gravity"
        );
        let our_joints: Vec<&str> = model
            .links
            .iter()
            .filter(|l| l.joint.kind != shac::sim::model::JointType::Fixed)
            .map(|l| l.joint.name.as_str())
            .collect();
        let mj_joints: Vec<&str> = fx["jnt_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap())
            .collect();
        assert_eq!(our_joints, mj_joints, "{what}: joint order");

        let bodies = fx["bodies"].as_array().unwrap();
        // MuJoCo body i + 1 is bodies[i]; a body is static when it and its ancestors have no joint.
        let mut is_static = vec![true];
        let mut moving_bodies = 0;
        for b in bodies {
            let parent = b["parent"].as_u64().unwrap() as usize;
            let stat = is_static[parent] && b["njnt"].as_u64().unwrap() == 0;
            is_static.push(stat);
            let name = b["name"].as_str().unwrap();
            let link = model.links.iter().rposition(|l| l.name == name);
            if stat {
                assert!(link.is_none(), "{what}: static body {name} became a link");
                continue;
            }
            moving_bodies += 1;
            let link =
                &model.links[link.unwrap_or_else(|| panic!("{what}: no link for body {name}"))];
            let mass = b["mass"].as_f64().unwrap();
            assert!(
                close(&[link.inertia.mass], &[mass], 1e-9, 0.0),
                "{what}: mass of {name}: {} vs {mass}",
                link.inertia.mass
            );
            // Our COM is in the last link's frame, at the last joint's anchor.
            let anchor = numbers(&b["last_joint_pos"]);
            let com: Vec<f64> = (0..3).map(|k| link.inertia.com[k] + anchor[k]).collect();
            let ipos = numbers(&b["ipos"]);
            assert!(
                close(&com, &ipos, 1e-9, 1e-6),
                "{what}: COM of {name}: {com:?} vs {ipos:?}"
            );
            // MuJoCo's principal frame, rebuilt here: R(iquat)·diag(inertia)·R(iquat)ᵀ.
            let q = numbers(&b["iquat"]);
            let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q[0], q[1], q[2], q[3],
            ))
            .to_rotation_matrix()
            .into_inner();
            let full =
                r * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::from_vec(numbers(
                    &b["inertia"],
                ))) * r.transpose();
            assert!(
                close(link.inertia.inertia.as_slice(), full.as_slice(), 1e-9, 1e-6),
                "{what}: inertia of {name}:\n{}\nvs MuJoCo\n{full}",
                link.inertia.inertia
            );
        }
        // Every body of the fixtures is named, so distinct link names are the moving bodies.
        let names: std::collections::BTreeSet<&str> =
            model.links.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(
            names.len(),
            moving_bodies,
            "{what}: one chain of links per moving body"
        );
    }
}

use shac::sim::mjcf::BuiltinModel;
use shac::sim::model::ShapeKind;

/// Joint names in link order (fixed links left out).
fn joint_names(m: &Model) -> Vec<&str> {
    m.links
        .iter()
        .filter(|l| l.joint.kind != shac::sim::model::JointType::Fixed)
        .map(|l| l.joint.name.as_str())
        .collect()
}

/// Each built-in model loads with the joint order, action order (actuator dofs), total mass
/// and contact-point count of the SHAC paper's environments as DiffRL builds them (Xu et al.
/// 2022, appendix; DiffRL's `envs/` and `envs/assets/`).
#[test]
fn builtin_models_have_the_specified_structure() {
    let leg = |s: &str| {
        ["hip_x", "hip_z", "hip_y", "knee", "ankle_y", "ankle_x"].map(|j| format!("{s}_{j}"))
    };
    let arm = |s: &str| ["shoulder1", "shoulder2", "elbow"].map(|j| format!("{s}_{j}"));
    let humanoid: Vec<String> = ["root", "abdomen_z", "abdomen_y", "abdomen_x"]
        .iter()
        .map(|s| s.to_string())
        .chain(leg("right"))
        .chain(leg("left"))
        .chain(arm("right"))
        .chain(arm("left"))
        .collect();
    let ant: Vec<String> = std::iter::once("root".to_string())
        .chain((1..=4).flat_map(|i| [format!("hip_{i}"), format!("ankle_{i}")]))
        .collect();
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    // (model, joints, actuated dofs, reference mass (kg), half-width of its rounding (kg),
    // spheres, capsules, boxes)
    type Case = (
        BuiltinModel,
        Vec<String>,
        std::ops::Range<usize>,
        f64,
        f64,
        [usize; 3],
    );
    let cases: Vec<Case> = vec![
        (
            BuiltinModel::Cartpole,
            names(&["cart", "pole"]),
            0..1,
            52.5,
            1e-12,
            [0, 0, 2],
        ),
        (
            BuiltinModel::Hopper,
            names(&[
                "rootx",
                "rootz",
                "rooty",
                "thigh_joint",
                "leg_joint",
                "foot_joint",
            ]),
            3..6,
            15.8,
            0.05,
            [0, 4, 0],
        ),
        (
            BuiltinModel::HalfCheetah,
            names(&[
                "ignorex", "ignorez", "ignorey", "bthigh", "bshin", "bfoot", "fthigh", "fshin",
                "ffoot",
            ]),
            3..9,
            21.2,
            0.05,
            [0, 8, 0],
        ),
        (BuiltinModel::Ant, ant, 6..14, 182.0, 0.5, [1, 12, 0]),
        (
            BuiltinModel::Humanoid,
            humanoid,
            6..27,
            40.8,
            0.05,
            [3, 16, 0],
        ),
    ];
    for (which, joints, actuated, mass, tol, shapes) in cases {
        let m = which.load().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(joint_names(&m), joints, "{which:?}: joint order");
        let dofs: Vec<usize> = m.actuators.iter().map(|a| a.dof).collect();
        assert_eq!(
            dofs,
            actuated.collect::<Vec<_>>(),
            "{which:?}: one motor per actuated dof, in joint order"
        );
        assert!(
            (m.total_mass() - mass).abs() <= tol,
            "{which:?}: mass {} vs the reference's {mass}",
            m.total_mass()
        );
        // The reference's contact-point counts (Ant 25, Hopper 8, Cheetah 16, Humanoid 35) are one per
        // sphere and two per capsule of these shapes.
        let count = |f: fn(&ShapeKind) -> bool| {
            m.links
                .iter()
                .flat_map(|l| &l.shapes)
                .filter(|s| f(&s.kind))
                .count()
        };
        let found = [
            count(|k| matches!(k, ShapeKind::Sphere { .. })),
            count(|k| matches!(k, ShapeKind::Capsule { .. })),
            count(|k| matches!(k, ShapeKind::Box { .. })),
        ];
        assert_eq!(found, shapes, "{which:?}: spheres, capsules, boxes");
        assert!(
            m.contacts.is_empty(),
            "{which:?}: the ground is off in a loaded model"
        );
        assert_eq!(m.gravity, nalgebra::Vector3::new(0.0, 0.0, -9.81));
    }
    // The cart-pole's bodies exactly (DiffRL's `envs/cartpole_swing_up.py`): cart 0.5×0.5×0.2 m and pole 0.05×0.05×1 m at
    // 1000 kg/m³, the pole's centre 0.5 m along it.
    let m = BuiltinModel::Cartpole.load().unwrap();
    assert!(
        (m.links[0].inertia.mass - 50.0).abs() < 1e-12
            && (m.links[1].inertia.mass - 2.5).abs() < 1e-12
    );
    assert!((m.links[1].inertia.com - nalgebra::Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-15);
}

/// The original DiffRL files (`envs/assets/` of DiffRL's repository; skipped where absent, see
/// `shac_oracles::external`) load with our joint order, and give
/// our masses body by body once their own mass settings are undone: the ant file's density 5
/// (ours is 1000, which the reference uses) and the cheetah's settotalmass = 14 (the reference
/// ignores it; ours are the capsules at density 1000). Hopper and humanoid agree as they are.
#[test]
fn reference_files_give_our_masses() {
    let files = ["hopper.xml", "ant.xml", "half_cheetah.xml", "humanoid.xml"];
    let Some(assets) = shac_oracles::external::reference_files(env!("CARGO_MANIFEST_DIR"), "diffrl", &files, "reference_files_give_our_masses") else {
        return;
    };
    let cases = [
        (BuiltinModel::Hopper, "hopper.xml"),
        (BuiltinModel::Ant, "ant.xml"),
        (BuiltinModel::HalfCheetah, "half_cheetah.xml"),
        (BuiltinModel::Humanoid, "humanoid.xml"),
    ];
    for (which, file) in cases {
        let path = assets.join(file);
        let reference = shac::sim::mjcf::load_file_for_dynamics(&path).unwrap_or_else(|e| panic!("{e}"));
        let ours = which.load().unwrap();
        assert_eq!(
            joint_names(&reference),
            joint_names(&ours),
            "{file}: joint order"
        );
        let scale = match which {
            BuiltinModel::Ant => 1000.0 / 5.0,
            BuiltinModel::HalfCheetah => ours.total_mass() / 14.0,
            _ => 1.0,
        };
        for link in ours.links.iter().filter(|l| l.inertia.mass > 0.0) {
            let r = &reference.links[reference
                .links
                .iter()
                .rposition(|l| l.name == link.name)
                .unwrap()];
            // 1e-12: the same volumes at a scaled density; only rounding differs.
            let rel = (r.inertia.mass * scale - link.inertia.mass).abs() / link.inertia.mass;
            assert!(
                rel < 1e-12,
                "{file}: body {}: {} × {scale} vs ours {}",
                link.name,
                r.inertia.mass,
                link.inertia.mass
            );
            // Same centres and tensors (scaled): 1e-6 covers the reference's rounded quaternions
            // (0.707107 for cos 45°, a relative error of 3e-7).
            assert!(
                (r.inertia.com - link.inertia.com).norm() < 1e-6,
                "{file}: COM of {}",
                link.name
            );
            let diff = (r.inertia.inertia * scale - link.inertia.inertia).norm();
            assert!(
                diff <= 1e-6 * link.inertia.inertia.norm(),
                "{file}: inertia of {}",
                link.name
            );
        }
    }
}

/// World frames of the links at q: T = T_parent · x_pj · X_J(q), with X_J a rotation about the
/// axis by q (hinge), a translation along it (slide), the rotation of the unit quaternion
/// (w x y z) (ball), or the pose (position, quaternion) itself (free). A test-local forward
/// kinematics, written only to check the loader's link chains against MuJoCo's.
fn link_frames(m: &Model, q: &[f64]) -> Vec<nalgebra::Isometry3<f64>> {
    use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion};
    use shac::sim::model::JointType;
    let quat = |i: usize| {
        UnitQuaternion::from_quaternion(Quaternion::new(q[i], q[i + 1], q[i + 2], q[i + 3]))
    };
    let mut frames: Vec<Isometry3<f64>> = Vec::new();
    for link in &m.links {
        let j = &link.joint;
        let s = j.q_start;
        let motion = match j.kind {
            JointType::Revolute => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(j.axis), q[s]),
            ),
            JointType::Prismatic => Isometry3::from_parts(
                Translation3::from(j.axis * q[s]),
                UnitQuaternion::identity(),
            ),
            JointType::Ball => Isometry3::from_parts(Translation3::identity(), quat(s)),
            JointType::Free => {
                Isometry3::from_parts(Translation3::new(q[s], q[s + 1], q[s + 2]), quat(s + 3))
            }
            JointType::Fixed => Isometry3::identity(),
        };
        let parent = link.parent.map_or(Isometry3::identity(), |p| frames[p]);
        frames.push(parent * link.x_pj * motion);
    }
    frames
}

/// The link chains (x_pj, axes, q layout) reproduce MuJoCo's body poses at every fixture state:
/// a body's frame is its last link's frame translated back by the last joint's anchor.
///
/// Tolerance 1e-12 (m, and on rotation-matrix entries): a dozen composed transforms of unit
/// size accumulate ≈1e-15 of rounding; anything wrong in the mapping is of order 1.
#[test]
fn link_chains_reproduce_mujoco_kinematics() {
    for (file, fx, model) in fixtures() {
        let bodies = fx["bodies"].as_array().unwrap();
        for (k, state) in fx["states"].as_array().unwrap().iter().enumerate() {
            let frames = link_frames(&model, &numbers(&state["qpos"]));
            let (xpos, xquat) = (
                state["xpos"].as_array().unwrap(),
                state["xquat"].as_array().unwrap(),
            );
            for (i, b) in bodies.iter().enumerate() {
                let name = b["name"].as_str().unwrap();
                let Some(link) = model.links.iter().rposition(|l| l.name == name) else {
                    continue;
                };
                let anchor = nalgebra::Vector3::from_vec(numbers(&b["last_joint_pos"]));
                let body = frames[link] * nalgebra::Translation3::from(-anchor);
                let p = numbers(&xpos[i]);
                let qm = numbers(&xquat[i]);
                let r_mj = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    qm[0], qm[1], qm[2], qm[3],
                ))
                .to_rotation_matrix()
                .into_inner();
                let r = body.rotation.to_rotation_matrix().into_inner();
                assert!(
                    close(body.translation.vector.as_slice(), &p, 1e-12, 1.0)
                        && close(r.as_slice(), r_mj.as_slice(), 1e-12, 1.0),
                    "{}: state {k}, body {name}: ours {body:?} vs MuJoCo {p:?} {qm:?}",
                    file.display()
                );
            }
        }
    }
}

/// Every shape sits where MuJoCo puts its geom: sphere centres, capsule end points
/// (pos ± R(quat)·(0, 0, h) in MuJoCo, where our capsules run along their local x), box poses,
/// and the sizes. Cylinders and ellipsoids have no shape.
///
/// Tolerance 1e-12 (m and rotation entries): MuJoCo and we resolve `fromto` and orientations
/// with the same formulas; only rounding differs.
#[test]
fn shapes_match_mujoco_geoms() {
    use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
    for (file, fx, model) in fixtures() {
        for b in fx["bodies"].as_array().unwrap() {
            let name = b["name"].as_str().unwrap();
            let Some(link) = model.links.iter().rposition(|l| l.name == name) else {
                continue;
            };
            let to_body = Translation3::from(Vector3::from_vec(numbers(&b["last_joint_pos"])));
            let geoms: Vec<&serde_json::Value> = b["geoms"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|g| matches!(g["type"].as_str(), Some("sphere" | "capsule" | "box")))
                .collect();
            let shapes = &model.links[link].shapes;
            let what = format!("{}: body {name}", file.display());
            assert_eq!(shapes.len(), geoms.len(), "{what}: shape count");
            for (shape, g) in shapes.iter().zip(geoms) {
                let size = numbers(&g["size"]);
                let pos = Vector3::from_vec(numbers(&g["pos"]));
                let q = numbers(&g["quat"]);
                let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
                let pose = to_body * shape.pose;
                let at = |p: Vector3<f64>| pose.transform_point(&Point3::from(p)).coords;
                let near = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() <= 1e-12;
                match shape.kind {
                    ShapeKind::Sphere { radius } => {
                        assert_eq!(g["type"], "sphere", "{what}");
                        assert!(
                            (radius - size[0]).abs() <= 1e-12 && near(at(Vector3::zeros()), pos),
                            "{what}: sphere"
                        );
                    }
                    ShapeKind::Capsule {
                        radius,
                        half_length,
                    } => {
                        assert_eq!(g["type"], "capsule", "{what}");
                        let axis = r * Vector3::z() * size[1];
                        let ends = (
                            at(Vector3::x() * half_length),
                            at(-Vector3::x() * half_length),
                        );
                        assert!(
                            (radius - size[0]).abs() <= 1e-12
                                && (half_length - size[1]).abs() <= 1e-12
                                && near(ends.0, pos + axis)
                                && near(ends.1, pos - axis),
                            "{what}: capsule ends {ends:?} vs MuJoCo {:?}",
                            (pos + axis, pos - axis)
                        );
                    }
                    ShapeKind::Box { half_extents } => {
                        assert_eq!(g["type"], "box", "{what}");
                        let rot_err = (pose.rotation.to_rotation_matrix().into_inner()
                            - r.to_rotation_matrix().into_inner())
                        .norm();
                        assert!(
                            near(half_extents, Vector3::from_vec(size.clone()))
                                && near(at(Vector3::zeros()), pos)
                                && rot_err <= 1e-12,
                            "{what}: box"
                        );
                    }
                }
            }
        }
    }
}

/// Models whose bodies take their mass and inertia from STL and OBJ meshes (fixtures/meshes,
/// made by its `make_fixtures.py` with MuJoCo 4.0.1: every `inertia` mode but convex, `scale`
/// with a mirror, `refpos`/`refquat`, geom poses, `mass`/`density`, a default mesh scale, an
/// inline mesh, `meshdir`, a binary STL whose header starts with "solid "): the mass matrix,
/// bias and passive forces and qacc agree with MuJoCo's to 1e-9 relative at qpos0 and at
/// random states, as for the Gymnasium models.
#[test]
fn mesh_models_match_mujoco() {
    let failures = crate::sim_mujoco::dynamics_fixture_failures("fixtures/meshes", 2);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A model of one free body made of the mesh file `file` (in fixtures/meshes/assets).
fn one_mesh_body(file: &str) -> Result<Model, shac::sim::mjcf::MjcfError> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/meshes/models");
    let path = std::env::temp_dir().join(format!("shac_mesh_{}_{}.xml", std::process::id(), file.replace(['.', '/'], "_")));
    let xml = format!(
        r#"<mujoco><compiler meshdir="{}"/><asset><mesh name="m" file="{file}"/></asset>
           <worldbody><body><freejoint/><geom type="mesh" mesh="m"/></body></worldbody></mujoco>"#,
        dir.join("../assets").display()
    );
    std::fs::write(&path, xml).unwrap();
    let model = shac::sim::mjcf::load_file(&path);
    std::fs::remove_file(&path).unwrap();
    model
}

/// The readers agree where MuJoCo cannot be asked: an ASCII STL gives the model of the same
/// binary STL (MuJoCo refuses ASCII STL), an OBJ with a second object gives the model of its
/// first object alone (MuJoCo's decoder reads only the first), and a binary STL whose header
/// starts with "solid " is read as binary.
#[test]
fn mesh_readers_agree() {
    let links = |file: &str| format!("{:?}", one_mesh_body(file).unwrap_or_else(|e| panic!("{e}")).links);
    let binary = links("wedge.stl");
    assert_eq!(links("wedge_ascii.stl"), binary);
    assert_eq!(links("wedge_solid_header.stl"), binary);
    assert_eq!(links("lprism_two_objects.obj"), links("lprism.obj"));
}
