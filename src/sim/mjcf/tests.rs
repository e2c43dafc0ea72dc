//! The loader on small hand-written files: mapping rules, and each kind of error with its line.

use super::*;
use approx::assert_relative_eq;

/// Wraps a worldbody's contents in a minimal model, after `head` (compiler, defaults, …).
fn model(head: &str, world: &str) -> String {
    format!("<mujoco>\n{head}\n<worldbody>\n{world}\n</worldbody>\n</mujoco>\n")
}

fn load(xml: &str) -> Result<Model, MjcfError> {
    load_str(xml, "test.xml")
}

/// Loads for the dynamics ([`Purpose::Dynamics`]: any integrator, fluid and tendon forces).
fn load_dynamics(xml: &str) -> Result<Model, MjcfError> {
    load_str_for(xml, "test.xml", Purpose::Dynamics)
}

/// The error's kind and line, or a panic naming the unexpected success.
fn error_of(xml: &str) -> (MjcfErrorKind, u32) {
    match load(xml) {
        Ok(_) => panic!("loaded, expected an error:\n{xml}"),
        Err(e) => {
            assert_eq!(e.source_name, "test.xml");
            assert!(
                e.to_string().starts_with(&format!("test.xml:{}:", e.line)),
                "{e}"
            );
            (e.kind, e.line)
        }
    }
}

#[test]
fn sphere_mass_and_inertia_follow_density() {
    // A sphere of radius 0.1 at density 500: m = 500·4/3·π·0.001, I = 2/5·m·r².
    let m = load(&model(
        "",
        r#"<body><joint type="slide"/><geom size="0.1" density="500"/></body>"#,
    ))
    .unwrap();
    let mass = 500.0 * 4.0 / 3.0 * std::f64::consts::PI * 1e-3;
    assert_relative_eq!(m.total_mass(), mass, max_relative = 1e-15);
    assert_relative_eq!(
        m.links[0].inertia.inertia,
        Matrix3::identity() * 0.4 * mass * 0.01,
        max_relative = 1e-15
    );
}

#[test]
fn several_joints_make_a_chain_with_mass_on_the_last_link() {
    let xml = model(
        r#"<compiler angle="radian"/>"#,
        r#"<body name="b" pos="1 2 3">
             <joint name="j1" type="slide" axis="2 0 0" pos="0 0 -1"/>
             <joint name="j2" pos="0.5 0 0" axis="0 1 0" range="-1 1"/>
             <geom size="0.1" pos="0.5 0 0"/>
           </body>"#,
    );
    let m = load(&xml).unwrap();
    assert_eq!(m.links.len(), 2);
    assert_eq!((m.nq, m.nv), (2, 2));
    assert_eq!(m.links[0].inertia.mass, 0.0);
    assert_eq!(m.links[1].parent, Some(0));
    assert_eq!(m.links[0].joint.axis, Vector3::x());
    assert_eq!(m.links[0].joint.kind, JointType::Prismatic);
    assert_eq!(m.links[1].joint.range, Some((-1.0, 1.0)));
    // Link 0 at the anchor (0,0,-1) of the body at (1,2,3); link 1 at (0.5,0,0) - (0,0,-1).
    assert_relative_eq!(
        m.links[0].x_pj.translation.vector,
        Vector3::new(1.0, 2.0, 2.0)
    );
    assert_relative_eq!(
        m.links[1].x_pj.translation.vector,
        Vector3::new(0.5, 0.0, 1.0)
    );
    // The sphere at (0.5,0,0) in the body frame is at the anchor of j2: COM 0 in link 1.
    assert_relative_eq!(m.links[1].inertia.com, Vector3::zeros());
    assert_relative_eq!(
        m.links[1].shapes[0].pose.translation.vector,
        Vector3::zeros()
    );
    assert!(m.contacts.is_empty(), "the ground is off in a loaded model");
}

#[test]
fn free_joint_pose_goes_to_qpos0_and_welded_bodies_are_fixed_links() {
    let xml = model(
        "",
        r#"<body pos="0 0 1" euler="0 0 90"><freejoint name="root"/><geom size="0.1"/>
             <body pos="1 0 0"><geom type="box" size="0.1 0.2 0.3"/></body>
           </body>"#,
    );
    let m = load(&xml).unwrap();
    assert_eq!(m.links[0].joint.kind, JointType::Free);
    assert_eq!(m.links[1].joint.kind, JointType::Fixed);
    assert_eq!((m.nq, m.nv), (7, 6));
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let expected = [0.0, 0.0, 1.0, h, 0.0, 0.0, h];
    for (a, b) in m.qpos0.iter().zip(expected) {
        assert_relative_eq!(*a, b, epsilon = 1e-15);
    }
    assert_eq!(m.links[1].shapes.len(), 1);
}

#[test]
fn defaults_classes_and_childclass_resolve_in_order() {
    let head = r#"<default>
        <joint damping="1"/>
        <default class="a"><joint damping="2" stiffness="3"/>
          <default class="b"><joint damping="4"/></default>
        </default>
      </default>"#;
    let world = r#"<body childclass="a"><joint name="x"/><geom size="1"/>
        <body><joint name="y" class="b"/><joint name="z" damping="7"/><geom size="1"/></body></body>
      <body><joint name="w"/><geom size="1"/></body>"#;
    let m = load(&model(head, world)).unwrap();
    let joint = |n: &str| &m.links[m.joint_by_name(n).unwrap()].joint;
    assert_eq!((joint("x").damping, joint("x").stiffness), (2.0, 3.0));
    assert_eq!((joint("y").damping, joint("y").stiffness), (4.0, 3.0));
    assert_eq!((joint("z").damping, joint("z").stiffness), (7.0, 3.0));
    assert_eq!((joint("w").damping, joint("w").stiffness), (1.0, 0.0));
}

#[test]
fn motors_map_to_dofs_and_general_folds_its_gain() {
    let xml = "<mujoco><worldbody><body><joint name=\"a\"/><joint name=\"b\"/><geom size=\"1\"/></body></worldbody>\
        <actuator><motor joint=\"b\" gear=\"150\"/><general joint=\"a\" gear=\"2 0 0 0 0 0\" gainprm=\"3\"/></actuator></mujoco>";
    let m = load(xml).unwrap();
    assert_eq!((m.actuators[0].dof, m.actuators[0].gear), (1, 150.0));
    assert_eq!((m.actuators[1].dof, m.actuators[1].gear), (0, 6.0));
}

#[test]
fn settotalmass_scales_every_body() {
    let xml = model(
        r#"<compiler settotalmass="3"/>"#,
        r#"<body><joint/><geom size="0.1"/><body><joint/><geom size="0.2"/></body></body>"#,
    );
    let m = load(&xml).unwrap();
    assert_relative_eq!(m.total_mass(), 3.0, max_relative = 1e-15);
    assert_relative_eq!(
        m.links[1].inertia.mass / m.links[0].inertia.mass,
        8.0,
        max_relative = 1e-14
    );
}

/// A unit right tetrahedron, faces outward (counter-clockwise seen from outside).
const TET: &str = r#"<mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1" face="0 2 1  0 1 3  0 3 2  1 2 3"/>"#;

/// The mesh computation on solids with known answers: the unit cube (V = 1, c = ½(1, 1, 1),
/// J = E/6) in the volume modes; as a shell, area 6 and J = 5/3·E (a unit face contributes 1/6
/// about its normal and 1/12 + ¼ about an in-plane axis through the centre: 2·(1/6) + 4·(1/3));
/// and the unit right tetrahedron: V = 1/6, c = ¼(1, 1, 1), about c moments 1/80 and
/// off-diagonal entries −∫xy dV = −(1/120 − V/16) = 1/480.
#[test]
fn mesh_mass_properties_have_the_known_values() {
    use super::mesh::{mesh_mass, MeshInertia};
    let v: Vec<Vector3<f64>> = (0..8).map(|k| Vector3::new((k & 1) as f64, ((k >> 1) & 1) as f64, ((k >> 2) & 1) as f64)).collect();
    // Outward triangles of the cube, two per face.
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let faces: Vec<[usize; 3]> = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    for mode in [MeshInertia::Legacy, MeshInertia::Exact] {
        let m = mesh_mass(&v, &faces, mode).unwrap();
        assert_relative_eq!(m.measure, 1.0, max_relative = 1e-14);
        assert_relative_eq!(m.com, Vector3::repeat(0.5), max_relative = 1e-14);
        assert_relative_eq!(m.inertia, Matrix3::identity() / 6.0, max_relative = 1e-14, epsilon = 1e-15);
    }
    let shell = mesh_mass(&v, &faces, MeshInertia::Shell).unwrap();
    assert_relative_eq!(shell.measure, 6.0, max_relative = 1e-14);
    assert_relative_eq!(shell.inertia, Matrix3::identity() * 5.0 / 3.0, max_relative = 1e-14, epsilon = 1e-15);

    let tv = [Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
    let tf = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let t = mesh_mass(&tv, &tf, MeshInertia::Exact).unwrap();
    assert_relative_eq!(t.measure, 1.0 / 6.0, max_relative = 1e-14);
    assert_relative_eq!(t.com, Vector3::repeat(0.25), max_relative = 1e-14);
    let (d, p) = (1.0 / 80.0, 1.0 / 480.0);
    let expected = Matrix3::new(d, p, p, p, d, p, p, p, d);
    assert_relative_eq!(t.inertia, expected, max_relative = 1e-12);
}

#[test]
fn errors_name_the_line_and_the_reason() {
    use MjcfErrorKind as K;
    /// The file, the predicate its error kind must satisfy, and the expected line.
    type Case = (String, fn(&K) -> bool, u32);
    let cases: Vec<Case> = vec![
        // Each world starts on line 4 (mujoco, head, worldbody).
        (
            model("", "<body><joint type=\"screw\"/></body>"),
            |k| matches!(k, K::UnknownJointType(t) if t == "screw"),
            4,
        ),
        (
            model("", "<body><joint/>\n<geom type=\"capsule\"/></body>"),
            |k| matches!(k, K::MissingAttribute { attribute, .. } if attribute == "size"),
            5,
        ),
        (
            model("", "<body pos=\"1 x 2\"><joint/></body>"),
            |k| matches!(k, K::BadNumber { attribute, .. } if attribute == "pos"),
            4,
        ),
        (
            model("", "<body pos=\"1 2\"><joint/></body>"),
            |k| matches!(k, K::BadNumber { .. }),
            4,
        ),
        (
            model("", "<body pos=\"nan 0 0\"><joint/></body>"),
            |k| matches!(k, K::BadNumber { .. }),
            4,
        ),
        (
            model("", "\n<body quat=\"0 0 0 0\"><joint/></body>"),
            |k| matches!(k, K::BadOrientation { attribute, .. } if attribute == "quat"),
            5,
        ),
        (
            model("", "<body quat=\"1 0 0 0\" euler=\"0 0 0\"><joint/></body>"),
            |k| matches!(k, K::Invalid(_)),
            4,
        ),
        (
            model("", "<body><joint class=\"nope\"/></body>"),
            |k| matches!(k, K::UnknownClass(c) if c == "nope"),
            4,
        ),
        (
            model("", "<body childclass=\"nope\"/>"),
            |k| matches!(k, K::UnknownClass(_)),
            4,
        ),
        (model("", "<joint/>"), |k| matches!(k, K::JointOnWorld), 4),
        (
            model("", "<freejoint/>"),
            |k| matches!(k, K::JointOnWorld),
            4,
        ),
        (
            model("", "<body><body><freejoint/></body></body>"),
            |k| matches!(k, K::Invalid(_)),
            4,
        ),
        (
            model("", "<body><geom type=\"hfield\"/></body>"),
            |k| matches!(k, K::UnknownGeomType(t) if t == "hfield"),
            4,
        ),
        (
            model("", "<body><geom type=\"mesh\"/></body>"),
            |k| matches!(k, K::MissingAttribute { attribute, .. } if attribute == "mesh"),
            4,
        ),
        (
            model("", "<body><geom type=\"mesh\" mesh=\"ghost\"/></body>"),
            |k| matches!(k, K::Invalid(m) if m.contains("ghost")),
            4,
        ),
        (
            model(&format!("<asset>{TET}</asset>"), "<body><geom type=\"box\" mesh=\"tet\"/></body>"),
            |k| matches!(k, K::Unsupported(m) if m.contains("fitted")),
            4,
        ),
        (
            model("<asset><mesh file=\"a.stl\"/></asset>", ""),
            |k| matches!(k, K::Unsupported(m) if m.contains("given as text")),
            2,
        ),
        (
            model("<asset><mesh name=\"a\" vertex=\"0 0 0 1 0 0 0 1 0 0 0 1\"/></asset>", ""),
            |k| matches!(k, K::Unsupported(m) if m.contains("convex hull")),
            2,
        ),
        (
            model(&format!("<asset>{}</asset>", TET.replace("/>", " inertia=\"convex\"/>")), ""),
            |k| matches!(k, K::Unsupported(m) if m.contains("convex")),
            2,
        ),
        (
            // One face turned over: two faces share a directed edge.
            model(&format!("<asset>{}</asset>", TET.replace("1 2 3\"", "1 3 2\" inertia=\"exact\"")), ""),
            |k| matches!(k, K::Mesh { reason, .. } if reason.contains("inconsistent orientation")),
            2,
        ),
        (
            // Every face turned over: the volume is negative.
            model(&format!("<asset>{}</asset>", TET.replace("0 2 1  0 1 3  0 3 2  1 2 3\"", "0 1 2  0 3 1  0 2 3  1 3 2\" inertia=\"exact\"")), ""),
            |k| matches!(k, K::Mesh { reason, .. } if reason.contains("negative")),
            2,
        ),
        (
            model("<asset><mesh name=\"flat\" vertex=\"0 0 0 1 0 0 0 1 0 1 1 0\" face=\"0 1 2 1 3 2\"/></asset>", ""),
            |k| matches!(k, K::Mesh { reason, .. } if reason.contains("too small")),
            2,
        ),
        (
            model("<asset><mesh name=\"t\" vertex=\"0 0 0 1 0 0 0 1 0 0 0 1\" face=\"0 1 4\"/></asset>", ""),
            |k| matches!(k, K::BadNumber { attribute, .. } if attribute == "face"),
            2,
        ),
        (
            model("", "<body><joint/><geom size=\"-1\"/></body>"),
            |k| matches!(k, K::BadNumber { .. }),
            4,
        ),
        (
            model("", "<body><joint axis=\"0 0 0\"/></body>"),
            |k| matches!(k, K::BadOrientation { .. }),
            4,
        ),
        (
            model("", "<body><joint limited=\"true\"/></body>"),
            |k| matches!(k, K::Invalid(_)),
            4,
        ),
        (
            model("", "<body><joint limited=\"maybe\"/></body>"),
            |k| matches!(k, K::BadKeyword { .. }),
            4,
        ),
        (
            model("", "<body><joint range=\"1 -1\"/></body>"),
            |k| matches!(k, K::BadNumber { .. }),
            4,
        ),
        (
            model(
                "",
                "<body><joint/><inertial mass=\"1\" diaginertia=\"1 1 1\"/></body>",
            ),
            |k| matches!(k, K::MissingAttribute { attribute, .. } if attribute == "pos"),
            4,
        ),
        (
            model(
                "",
                "<body><joint/><geom type=\"plane\" size=\"1 1 1\"/></body>",
            ),
            |k| matches!(k, K::Invalid(_)),
            4,
        ),
        (
            model("", "<frame/>"),
            |k| matches!(k, K::UnsupportedElement { .. }),
            4,
        ),
        (
            model("<compiler angle=\"grad\"/>", ""),
            |k| matches!(k, K::BadKeyword { .. }),
            2,
        ),
        (
            model("<compiler coordinate=\"global\"/>", ""),
            |k| matches!(k, K::Unsupported(_)),
            2,
        ),
        (
            model("", "<body><joint frictionloss=\"0.1\"/></body>"),
            |k| matches!(k, K::Unsupported(_)),
            4,
        ),
        (
            model("", "<body gravcomp=\"1\"><joint/></body>"),
            |k| matches!(k, K::Unsupported(_)),
            4,
        ),
        (
            model("<tendon><spatial><geom geom=\"g\"/></spatial></tendon>", ""),
            |k| matches!(k, K::Unsupported(_)),
            2,
        ),
        (
            model("<default><default/></default>", ""),
            |k| matches!(k, K::MissingAttribute { .. }),
            2,
        ),
        (
            "<mujoco><actuator><motor joint=\"ghost\"/></actuator></mujoco>".into(),
            |k| matches!(k, K::Invalid(_)),
            1,
        ),
        (
            "<mujoco><actuator><position joint=\"a\"/></actuator></mujoco>".into(),
            |k| matches!(k, K::Unsupported(_)),
            1,
        ),
        (
            "<mujoco>\n<worldbody>\n</body></mujoco>".into(),
            |k| matches!(k, K::Xml(_)),
            3,
        ),
        ("<mjcf/>".into(), |k| matches!(k, K::NotMujoco(_)), 1),
    ];
    for (xml, is_expected, line) in cases {
        let (kind, at) = error_of(&xml);
        assert!(is_expected(&kind), "unexpected error {kind:?} for\n{xml}");
        assert_eq!(at, line, "wrong line for {kind:?} in\n{xml}");
    }
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let e = load_file("/nonexistent/model.xml").unwrap_err();
    assert!(matches!(e.kind, MjcfErrorKind::Io(_)));
    assert!(e.to_string().contains("/nonexistent/model.xml"));
}

#[test]
fn a_bad_value_from_a_default_class_points_at_the_default() {
    let head = "<default>\n<joint damping=\"-1\"/>\n</default>";
    let (kind, line) = error_of(&model(head, "<body><joint/><geom size=\"1\"/></body>"));
    assert!(
        matches!(kind, MjcfErrorKind::BadNumber { ref attribute, .. } if attribute == "damping"),
        "{kind:?}"
    );
    assert_eq!(line, 3);
}

#[test]
fn settotalmass_counts_static_bodies_as_mujoco_does() {
    // MuJoCo 4.0.1 gives body masses [0, 5, 5] for this file: the static body's geom counts.
    let xml = model(
        r#"<compiler settotalmass="10"/>"#,
        r#"<geom size="1"/><body name="s"><geom size="1"/><body name="m"><joint/><geom size="1"/></body></body>"#,
    );
    let m = load(&xml).unwrap();
    assert_eq!(m.links.len(), 1);
    assert_relative_eq!(m.links[0].inertia.mass, 5.0, max_relative = 1e-15);
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let depth = 100_000;
    let xml = format!(
        "<mujoco><worldbody>{}{}</worldbody></mujoco>",
        "<body><joint/><geom size=\"1\"/>".repeat(depth),
        "</body>".repeat(depth)
    );
    let (kind, _) = error_of(&xml);
    assert!(matches!(kind, MjcfErrorKind::Unsupported(_)), "{kind:?}");
    let classes: String = (0..depth)
        .map(|i| format!("<default class=\"c{i}\">"))
        .collect();
    let xml = format!(
        "<mujoco><default>{classes}{}</default></mujoco>",
        "</default>".repeat(depth)
    );
    let (kind, _) = error_of(&xml);
    assert!(matches!(kind, MjcfErrorKind::Unsupported(_)), "{kind:?}");
}

#[test]
fn overflowing_axes_and_quaternions_are_errors() {
    for world in [
        r#"<body><joint axis="1e308 1e308 0"/><geom size="1"/></body>"#,
        r#"<body quat="1e308 1e308 1e308 1e308"><joint/><geom size="1"/></body>"#,
        r#"<body><joint/><geom size="1" axisangle="1e308 1e308 0 1"/></body>"#,
    ] {
        let (kind, _) = error_of(&model("", world));
        assert!(
            matches!(kind, MjcfErrorKind::BadOrientation { .. }),
            "{kind:?}"
        );
    }
}

#[test]
fn joint_ref_is_qpos0_and_springref_the_spring_target() {
    // A hinge with ref 30° and springref 10°: q = ref is the file's pose, so the body frame at
    // q = ref equals the one a ref-free file gives at q = 0; the spring pulls toward springref.
    let body = |attrs: &str| {
        model(
            "",
            &format!(
                r#"<body pos="0 0 1"><joint name="h" axis="0 1 0" stiffness="2" {attrs}/><geom size="0.1" pos="0.3 0 0"/>
                   <body pos="0.5 0 0"><joint type="slide" axis="1 0 0" {attrs}/><geom size="0.1"/></body></body>"#
            ),
        )
    };
    let with_ref = load(&body(r#"ref="30" springref="10""#)).unwrap();
    let plain = load(&body("")).unwrap();
    let (r, s) = (30f64.to_radians(), 10f64.to_radians());
    assert_eq!(with_ref.qpos0, vec![r, 30.0]);
    assert_relative_eq!(with_ref.links[0].joint.target, s, max_relative = 1e-15);
    assert_relative_eq!(with_ref.links[1].joint.target, 10.0, max_relative = 1e-15);
    let frames = |m: &Model, q: &[f64]| {
        let mut kin = crate::sim::kinematics::Kinematics::<f64>::new(m);
        crate::sim::kinematics::forward_kinematics(m, q, &mut kin).unwrap();
        kin.pose
    };
    for (q_ref, q_plain) in [([r, 30.0], [0.0, 0.0]), ([r + 0.4, 29.5], [0.4, -0.5])] {
        for (a, b) in frames(&with_ref, &q_ref).iter().zip(frames(&plain, &q_plain)) {
            assert_relative_eq!(a.rot, b.rot, epsilon = 1e-12);
            assert_relative_eq!(a.pos, b.pos, epsilon = 1e-12);
        }
    }
}

#[test]
fn option_and_flags_have_their_effect() {
    let world = r#"<body><joint damping="1" stiffness="2" range="-1 1"/><geom size="0.1"/></body>"#;
    let m = load_dynamics(&model(
        r#"<option timestep="0.005" density="1.2" viscosity="2e-5" wind="1 2 3" gravity="0 0 -3" iterations="50" solver="PGS">
             <flag gravity="disable" spring="disable" energy="enable"/></option>"#,
        world,
    ))
    .unwrap();
    assert_eq!(m.gravity, Vector3::zeros());
    assert_eq!(m.timestep, Some(0.005));
    assert_eq!(m.medium.density, 1.2);
    assert_eq!(m.medium.viscosity, 2e-5);
    assert_eq!(m.medium.wind, Vector3::new(1.0, 2.0, 3.0));
    assert_eq!((m.links[0].joint.stiffness, m.links[0].joint.damping), (0.0, 1.0));
    let m = load(&model(r#"<option><flag damper="disable" limit="disable"/></option>"#, world)).unwrap();
    assert_eq!((m.links[0].joint.stiffness, m.links[0].joint.damping, m.links[0].joint.range), (2.0, 0.0, None));
}

#[test]
fn option_refusals_name_the_attribute() {
    let world = r#"<body><joint/><geom size="0.1"/></body>"#;
    for (head, needle) in [
        (r#"<option bogus="1"/>"#, "attribute \"bogus\" of <option>"),
        (r#"<option><flag bogus="disable"/></option>"#, "attribute \"bogus\" of <flag>"),
        (r#"<option><flag actuation="disable"/></option>"#, "actuation"),
        (r#"<option><flag override="enable"/></option>"#, "override"),
        (r#"<option><flag gravity="off"/></option>"#, "enable or disable"),
        (r#"<option density="-1"/>"#, "must not be negative"),
        (r#"<option integrator="RK4"/>"#, "integrator Rk4"),
    ] {
        let e = load(&model(head, world)).unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.to_string().contains(needle), "{head}: {e}");
    }
    // The dynamics (no stepping) accept every integrator.
    let xml = model(r#"<option integrator="implicitfast"/>"#, world);
    assert!(load_str_for(&xml, "test.xml", Purpose::Dynamics).is_ok());
}

#[test]
fn fixed_tendons_are_read_and_checked() {
    let head = r#"<default><tendon stiffness="3"/></default>"#;
    let world = r#"<body><joint name="a" springref="20"/><geom size="0.1"/>
                     <body><joint name="b" type="slide"/><joint name="c" type="ball"/><geom size="0.1"/></body></body>"#;
    let with = |tendon: &str| format!("<mujoco>{head}<worldbody>{world}</worldbody><tendon>{tendon}</tendon></mujoco>");
    let m = load_dynamics(&with(
        r#"<fixed name="t" damping="0.5" range="-1 1" limited="true"><joint joint="a" coef="2"/><joint joint="b" coef="-1"/></fixed>
           <fixed springlength="0.1 0.3"><joint joint="b" coef="1"/></fixed>"#,
    ))
    .unwrap();
    let t = &m.tendons[0];
    assert_eq!((t.stiffness, t.damping, t.range), (3.0, 0.5, Some((-1.0, 1.0))));
    assert!(matches!(&t.path, crate::sim::tendon::TendonPath::Fixed(j) if j.len() == 2));
    // Default spring length: the length at the joints' springref, 2·20°.
    let l0 = 2.0 * 20f64.to_radians();
    assert_relative_eq!(t.lengthspring.0, l0, max_relative = 1e-15);
    assert_eq!(m.tendons[1].lengthspring, (0.1, 0.3));
    for (tendon, needle) in [
        (r#"<fixed><joint joint="z" coef="1"/></fixed>"#, "no joint named \"z\""),
        (r#"<fixed><joint joint="c" coef="1"/></fixed>"#, "hinge and slide"),
        (r#"<fixed frictionloss="1"><joint joint="a" coef="1"/></fixed>"#, "frictionloss"),
        (r#"<fixed springlength="0.3 0.1"><joint joint="a" coef="1"/></fixed>"#, "lower must not exceed upper"),
    ] {
        let e = load_dynamics(&with(tendon)).unwrap_err();
        assert!(e.to_string().contains(needle), "{tendon}: {e}");
    }
}

/// Spatial tendons: each site on the link its body moves with (the last link of a body with
/// several joints, shifted by that joint's anchor; a welded body's own link; the world for a
/// static body), `<default><site>` classes applied; the default spring length is the length at
/// `qpos_spring` (hinges at their springref); wrapping, pulleys and malformed paths are refused
/// with their line.
#[test]
fn spatial_tendons_are_read_and_checked() {
    use crate::sim::tendon::{Site, TendonPath};
    let head = r#"<default><default class="c"><site pos="0 0 -0.4"/></default></default>"#;
    let world = r#"<site name="w" pos="1 2 3"/>
        <body name="fixedbase" pos="0 0 1"><site name="s" pos="0 0.5 0"/></body>
        <body name="a" pos="0 0 2"><joint name="h" axis="0 1 0" springref="90"/><joint type="slide" axis="1 0 0" pos="0.1 0 0"/>
          <geom size="0.1"/><site name="a1" pos="0.3 0 0"/>
          <body pos="0 0 -1"><geom size="0.1"/><site name="welded" class="c"/></body></body>"#;
    let with = |tendon: &str| format!("<mujoco>\n{head}\n<worldbody>{world}</worldbody>\n<tendon>\n{tendon}\n</tendon></mujoco>");
    let m = load_dynamics(&with(
        r#"<spatial name="t" stiffness="2" damping="0.5" range="0 9"><site site="w"/><site site="s"/><site site="a1"/><site site="welded"/></spatial>
           <spatial springlength="1.5"><site site="w"/><site site="s"/></spatial>"#,
    ))
    .unwrap();
    let t = &m.tendons[0];
    assert_eq!((t.stiffness, t.damping, t.range), (2.0, 0.5, Some((0.0, 9.0))));
    let TendonPath::Spatial(sites) = &t.path else { panic!("{t:?}") };
    let site = |name: &str, link: Option<usize>, local: [f64; 3]| Site { name: name.into(), link, local: local.into() };
    // Links: 0 the hinge (anchor at the body origin), 1 the slide at (0.1, 0, 0) holding the
    // body, 2 the welded child.
    let expected = [site("w", None, [1.0, 2.0, 3.0]), site("s", None, [0.0, 0.5, 1.0]), site("a1", Some(1), [0.2, 0.0, 0.0]), site("welded", Some(2), [0.0, 0.0, -0.4])];
    assert_eq!(sites.len(), 4);
    for (got, want) in sites.iter().zip(&expected) {
        assert_eq!((&got.name, got.link), (&want.name, want.link));
        assert_relative_eq!(got.local, want.local, epsilon = 1e-15);
    }
    // qpos_spring: the hinge at 90° about y carries a1 from (0.3, 0, 2) to (0, 0, 1.7) and the
    // welded site from (0, 0, 0.6) to (−1.4, 0, 2).
    let (w, s) = (nalgebra::Vector3::new(1.0, 2.0, 3.0), nalgebra::Vector3::new(0.0, 0.5, 1.0));
    let (a1, welded) = (nalgebra::Vector3::new(0.0, 0.0, 1.7), nalgebra::Vector3::new(-1.4, 0.0, 2.0));
    let l0 = (s - w).norm() + (a1 - s).norm() + (welded - a1).norm();
    assert_relative_eq!(t.lengthspring.0, l0, max_relative = 1e-14);
    assert_eq!(t.lengthspring.0, t.lengthspring.1);
    assert_eq!(m.tendons[1].lengthspring, (1.5, 1.5));
    for (tendon, needle, line) in [
        (r#"<spatial><site site="w"/><geom geom="g"/><site site="s"/></spatial>"#, "wrapping around geoms", 9),
        (r#"<spatial><site site="w"/><pulley divisor="2"/><site site="s"/></spatial>"#, "pulleys", 9),
        (r#"<spatial><site site="w"/><joint joint="h"/></spatial>"#, "unsupported element <joint> inside <spatial>", 9),
        (r#"<spatial><site site="w"/><site site="ghost"/></spatial>"#, "no site named \"ghost\"", 9),
        (r#"<spatial><site/><site site="w"/></spatial>"#, "site", 9),
        (r#"<spatial><site site="w"/></spatial>"#, "at least two sites", 9),
        (r#"<spatial frictionloss="1"><site site="w"/><site site="s"/></spatial>"#, "frictionloss", 9),
    ] {
        let e = load_dynamics(&with(tendon)).unwrap_err();
        assert!(e.to_string().contains(needle) && e.line == line, "{tendon}: {e}");
    }
    let twice = with(r#"<spatial><site site="w"/><site site="s"/></spatial>"#).replace(r#"name="s""#, r#"name="w""#);
    assert!(load_dynamics(&twice).unwrap_err().to_string().contains("two sites are named \"w\""));
    let fromto = with(r#"<spatial><site site="w"/><site site="s"/></spatial>"#).replace(r#"name="s" pos="0 0.5 0""#, r#"name="s" type="capsule" size="0.1" fromto="0 0 0 0 1 0""#);
    assert!(load_dynamics(&fromto).unwrap_err().to_string().contains("fromto"));
    let far = with(r#"<spatial><site site="w"/><site site="s"/></spatial>"#)
        .replace(r#"<body name="fixedbase" pos="0 0 1">"#, r#"<body name="fixedbase" pos="0 0 1" euler="0 45 0">"#)
        .replace(r#"name="s" pos="0 0.5 0""#, r#"name="s" pos="1.5e308 0 1.5e308""#);
    assert!(load_dynamics(&far).unwrap_err().to_string().contains("overflows"));
}

/// A motor on a fixed tendon drives its joints through the moment arms: with ctrl (0.7, −0.2),
/// MuJoCo 4.0.1's `qfrc_actuator` for this model is (0.5·3·0.7 − 2·0.2, −1.5·3·0.7) =
/// (0.65, −3.15).
#[test]
fn tendon_motors_act_through_the_moment_arms() {
    let xml = r#"<mujoco><worldbody><body><joint name="a" axis="0 1 0"/><geom size="0.1" pos="0 0 -0.5"/>
        <body pos="0 0 -0.5"><joint name="b" type="slide" axis="1 0 0"/><geom size="0.1"/></body></body></worldbody>
        <tendon><fixed name="t" stiffness="2"><joint joint="a" coef="0.5"/><joint joint="b" coef="-1.5"/></fixed></tendon>
        <actuator><motor tendon="t" gear="3"/><motor joint="a" gear="2"/></actuator></mujoco>"#;
    let m = load(xml).unwrap();
    let mut kin = crate::sim::kinematics::Kinematics::<f64>::new(&m);
    crate::sim::kinematics::forward_kinematics(&m, &m.qpos0, &mut kin).unwrap();
    let mut qfrc = vec![0.0; m.nv];
    crate::sim::joint::actuator_forces(&m, &[0.7, -0.2], &kin, &mut qfrc);
    assert_relative_eq!(qfrc.as_slice(), [0.65, -3.15].as_slice(), max_relative = 1e-15);
    let mut ctrl_bar = vec![0.0; 2];
    let mut bar = crate::sim::kinematics::KinematicsBar::new(&m);
    crate::sim::joint::actuator_forces_vjp(&m, &[0.7, -0.2], &kin, &[1.0, 10.0], &mut ctrl_bar, &mut bar.pose, &mut bar.subspace);
    assert_relative_eq!(ctrl_bar.as_slice(), [3.0 * (0.5 - 15.0), 2.0].as_slice(), max_relative = 1e-15);
    for (bad, why) in [(r#"tendon="ghost""#, "no tendon"), (r#"tendon="t" joint="a""#, "not both")] {
        let text = xml.replace(r#"tendon="t" gear="3""#, bad);
        match load(&text) {
            Err(MjcfError { kind: MjcfErrorKind::Invalid(m), .. }) => assert!(m.contains(why), "{m}"),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn inertia_is_checked_as_mujocos_compiler_does() {
    // The cases and verdicts were measured with MuJoCo 4.0.1's compiler.
    let ok = [
        r#"<body><joint/><inertial pos="0 0 0" mass="1" diaginertia="1 1 2"/></body>"#,
        r#"<body><joint/><body pos="1 0 0"><geom size="0.1"/></body></body>"#,
        r#"<body><joint/><geom size="0.1"/><body/></body>"#,
        r#"<body><body><joint/><geom size=".1"/></body></body>"#,
    ];
    for world in ok {
        load(&model("", world)).unwrap_or_else(|e| panic!("{world}: {e}"));
    }
    let refused = [
        (r#"<body name="b"><joint/><inertial pos="0 0 0" mass="1" diaginertia="1 1 3"/></body>"#, "triangle"),
        (r#"<body name="b"><inertial pos="0 0 0" mass="1" diaginertia="1 1 3"/></body>"#, "triangle"),
        (r#"<body name="b"><joint/><inertial pos="0 0 0" mass="1" fullinertia="1 1 1 2 0 0"/></body>"#, "positive eigenvalues"),
        (r#"<body name="b"><joint/><inertial pos="0 0 0" mass="1" fullinertia="1 1 3 0 0 0"/></body>"#, "triangle"),
        (r#"<body name="b"><joint/><inertial pos="0 0 0" mass="1e-16" diaginertia="1 1 1"/></body>"#, "mjMINVAL"),
        (r#"<body name="b"><joint/><inertial pos="0 0 0" mass="1" diaginertia="0 0 0"/></body>"#, "mjMINVAL"),
        (r#"<body name="b"><joint/><body pos="1 0 0"><joint/><geom size="0.1"/></body></body>"#, "mjMINVAL"),
        (r#"<body name="b"><joint/><body pos="1 0 0"><inertial pos="0 0 0" mass="1" diaginertia="0 0 0"/></body></body>"#, "mjMINVAL"),
    ];
    for (world, needle) in refused {
        let e = load(&model("", world)).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(needle) && text.contains("body \"b\"") && e.line == 4, "{world}: {text}");
    }
}

#[test]
fn includes_nest_relative_to_the_including_file_and_errors_name_it() {
    let dir = std::env::temp_dir().join(format!("shac-mjcf-include-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("parts")).unwrap();
    let write = |name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    write("main.xml", "<mujoco>\n<include file=\"parts/defaults.xml\"/>\n<worldbody>\n<include file=\"parts/arm.xml\"/>\n</worldbody>\n</mujoco>\n");
    write("parts/defaults.xml", "<mujoco><default><joint damping=\"0.5\"/></default></mujoco>");
    // Nested, and relative to parts/ (the including file's directory).
    write("parts/arm.xml", "<mujoco>\n<body name=\"upper\"><joint/><geom size=\"0.1\"/>\n<include file=\"forearm.xml\"/></body>\n</mujoco>");
    write("parts/forearm.xml", "<mujoco><body name=\"fore\" pos=\"0 0 -1\"><joint/><geom size=\"0.1\"/></body></mujoco>");
    let m = load_file(dir.join("main.xml")).unwrap();
    assert_eq!(m.links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(), ["upper", "fore"]);
    assert!(m.links.iter().all(|l| l.joint.damping == 0.5));

    // An error inside an included file names that file and its line.
    write("parts/forearm.xml", "<mujoco>\n\n<body><joint type=\"twist\"/></body></mujoco>");
    let e = load_file(dir.join("main.xml")).unwrap_err();
    assert!(e.source_name.ends_with("forearm.xml") && e.line == 3, "{e}");
    assert!(matches!(e.kind, MjcfErrorKind::UnknownJointType(_)), "{e}");
    // A missing file: the including file and line, and the missing path.
    write("parts/arm.xml", "<mujoco>\n<body><joint/><geom size=\"0.1\"/>\n<include file=\"nowhere.xml\"/></body>\n</mujoco>");
    let e = load_file(dir.join("main.xml")).unwrap_err();
    assert!(e.source_name.ends_with("arm.xml") && e.line == 3 && e.to_string().contains("nowhere.xml"), "{e}");
    // A cycle.
    write("parts/arm.xml", "<mujoco>\n<include file=\"../main.xml\"/>\n</mujoco>");
    let e = load_file(dir.join("main.xml")).unwrap_err();
    assert!(e.source_name.ends_with("arm.xml") && e.line == 2 && e.to_string().contains("cycle"), "{e}");
    // Text has no directory to resolve against.
    let e = load_str("<mujoco>\n<include file=\"x.xml\"/></mujoco>", "t.xml").unwrap_err();
    assert!(e.line == 2 && e.to_string().contains("<include>"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
