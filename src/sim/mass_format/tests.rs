//! Loader tests: our own MASS fixture (`fixtures/mass/`: counts, filter, conventions at rest),
//! our own model, error positions, and, where the reference's files are present, the same
//! counts and conventions on SNU's human (152 of 284 muscles below the waist).

use std::path::PathBuf;

use super::*;
use crate::sim::model::JointType;

/// `fixtures/mass/`: a 14-node skeleton and 11 muscles of our own.
fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/mass")
}

fn load_fixture(filter: BodyFilter) -> Model {
    let dir = fixture_dir();
    load_files(dir.join("skeleton.xml"), Some(&dir.join("muscles.xml")), filter).unwrap()
}

/// The reference's MASS folder (`human.xml`, `muscle284.xml`), if present (else the test is
/// skipped, saying so).
fn snu_dir(test: &str) -> Option<PathBuf> {
    shac_oracles::external::reference_files(env!("CARGO_MANIFEST_DIR"), "snu", &["human.xml", "muscle284.xml"], test)
}

/// Each link's frame in the world at qpos0, composing x_pj (the free root's pose from qpos0).
fn rest_frames(model: &Model) -> Vec<Isometry3<f64>> {
    let mut frames: Vec<Isometry3<f64>> = Vec::new();
    for link in &model.links {
        let own = if link.joint.kind == JointType::Free {
            let q = &model.qpos0[link.joint.q_start..link.joint.q_start + 7];
            let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]));
            Isometry3::from_parts(Vector3::new(q[0], q[1], q[2]).into(), r)
        } else {
            link.x_pj
        };
        frames.push(match link.parent {
            Some(p) => frames[p] * own,
            None => own,
        });
    }
    frames
}

/// (force-producing, same-link) segment counts over all muscles.
fn segment_counts(model: &Model) -> (usize, usize) {
    let pairs = model.muscles.iter().flat_map(|m| m.path.windows(2));
    pairs.fold((0, 0), |(cross, same), w| {
        if w[0].link != w[1].link {
            (cross + 1, same)
        } else {
            (cross, same + 1)
        }
    })
}

#[test]
fn fixture_lower_body_counts() {
    let model = load_fixture(BodyFilter::LowerBody);
    assert_eq!(model.links.len(), 11);
    // 10 + 2·(6 + 3 + 0.6 + 0.2 + 0.2) = 30 kg; 1e-12 is float summation.
    assert!((model.total_mass() - 30.0).abs() < 1e-12, "{}", model.total_mass());
    // The three upper-body units touch dropped nodes.
    assert_eq!(model.muscles.len(), 8);
    assert_eq!(segment_counts(&model), (10, 4));
    assert_eq!(model.contacts.len(), 8 * 11);
    // Free pelvis (7/6), 4 ball joints (4/3), 6 revolute (1/1).
    assert_eq!((model.nq, model.nv), (29, 24));
    let tibia = &model.links[model.link_by_name("TibiaR").unwrap()].joint;
    assert_eq!((tibia.kind, tibia.range), (JointType::Revolute, Some((0.0, 2.3))));
    // MASS +x (the character's left) becomes world +y.
    assert_eq!(tibia.axis, Vector3::y());
    // Ball bounds are ignored; a revolute joint with one bound or none is open on that side.
    let joint = |name: &str| &model.links[model.link_by_name(name).unwrap()].joint;
    assert_eq!(joint("FemurL").range, None);
    assert_eq!(joint("FootThumbR").range, None);
    assert_eq!(joint("FootPinkyL").range, Some((-0.5, f64::INFINITY)));
    let talus = &model.links[model.link_by_name("TalusL").unwrap()];
    let gains = LinkGains::for_mass(0.6);
    assert_eq!(talus.joint.range, None);
    assert_eq!((talus.joint.limit_ke, talus.joint.stiffness), (gains.limit_ke, gains.stiffness));
    assert_eq!(gains.limit_ke, 1000.0 * 0.04);
}

#[test]
fn fixture_full_body_loads() {
    let model = load_fixture(BodyFilter::Full);
    assert_eq!(model.links.len(), 14);
    assert_eq!(model.muscles.len(), 11);
    assert_eq!(segment_counts(&model), (13, 5));
    // Three more ball joints: spine, neck, shoulder.
    assert_eq!((model.nq, model.nv), (29 + 12, 24 + 9));
    // Float summation only.
    assert!((model.total_mass() - 44.0).abs() < 1e-12);
}

#[test]
fn reference_lower_body_counts() {
    let Some(dir) = snu_dir("reference_lower_body_counts") else { return };
    let model = load_snu_dir(dir, BodyFilter::LowerBody).unwrap();
    assert_eq!(model.links.len(), 11);
    // The XML masses sum to 15 + 2·(7 + 3 + 0.6 + 0.2 + 0.2) = 37 kg; 1e-12 is float summation.
    assert!((model.total_mass() - 37.0).abs() < 1e-12, "{}", model.total_mass());
    assert_eq!(model.muscles.len(), 152);
    assert_eq!(segment_counts(&model), (198, 286));
    assert_eq!(model.contacts.len(), 88);
    // Free pelvis (7/6), 4 ball joints (4/3), 6 revolute (1/1): 29/24.
    assert_eq!((model.nq, model.nv), (29, 24));
    let tibia = &model.links[model.link_by_name("TibiaR").unwrap()].joint;
    assert_eq!((tibia.kind, tibia.range), (JointType::Revolute, Some((0.0, 2.3))));
    // MASS +x (the character's left) becomes world +y.
    assert_eq!(tibia.axis, Vector3::y());
    let talus = &model.links[model.link_by_name("TalusL").unwrap()];
    let gains = LinkGains::for_mass(0.6);
    assert_eq!(talus.joint.range, None);
    assert_eq!((talus.joint.limit_ke, talus.joint.stiffness), (gains.limit_ke, gains.stiffness));
    assert_eq!(gains.limit_ke, 1000.0 * 0.04);
}

#[test]
fn reference_full_body_loads() {
    let Some(dir) = snu_dir("reference_full_body_loads") else { return };
    let model = load_snu_dir(dir, BodyFilter::Full).unwrap();
    assert_eq!(model.links.len(), 23);
    assert_eq!(model.muscles.len(), 284);
    let xml_mass = 37.0 + 5.0 + 10.0 + 2.0 + 2.0 + 2.0 * (1.0 + 1.0 + 0.5 + 0.2);
    // Float summation only.
    assert!((model.total_mass() - xml_mass).abs() < 1e-12);
}

/// At rest, link frames composed from x_pj reproduce the file's frames through C: every box
/// centre sits at C·(body translation) and every via point at C·p. Tolerance: the files give
/// 4 decimals and the tilted bodies' rotations are projected to the nearest rotation, but
/// positions are carried through exact rigid transforms, so only rounding (1e-12 m) remains.
fn assert_rest_pose_reproduces_files(skeleton: &Path, muscles: &Path) {
    let model = load_files(skeleton, Some(muscles), BodyFilter::Full).unwrap();
    let frames = rest_frames(&model);
    let c = mass_to_world();
    let text = std::fs::read_to_string(skeleton).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    for node in doc.root_element().children().filter(|n| n.has_tag_name("Node")) {
        let link = model.link_by_name(node.attribute("name").unwrap()).unwrap();
        let t = node.children().find(|n| n.has_tag_name("Body")).unwrap();
        let t = t.children().find(|n| n.has_tag_name("Transformation")).unwrap();
        let p: Vec<f64> =
            t.attribute("translation").unwrap().split_whitespace().map(|w| w.parse().unwrap()).collect();
        let want = c * Vector3::new(p[0], p[1], p[2]);
        let centre = model.links[link].shapes[0].pose.translation.vector;
        let got = frames[link].transform_point(&centre.into()).coords;
        assert!((got - want).norm() < 1e-12, "{}: {got} vs {want}", model.links[link].name);
    }
    let muscles = std::fs::read_to_string(muscles).unwrap();
    let doc = roxmltree::Document::parse(&muscles).unwrap();
    let units = doc.root_element().children().filter(|n| n.has_tag_name("Unit"));
    for (unit, muscle) in units.zip(&model.muscles) {
        let points = unit.children().filter(|n| n.has_tag_name("Waypoint"));
        for (w, via) in points.zip(&muscle.path) {
            let p: Vec<f64> =
                w.attribute("p").unwrap().split_whitespace().map(|x| x.parse().unwrap()).collect();
            let want = c * Vector3::new(p[0], p[1], p[2]);
            let got = frames[via.link].transform_point(&via.local.into()).coords;
            assert!((got - want).norm() < 1e-12, "{}: {got} vs {want}", muscle.name);
        }
    }
}

#[test]
fn fixture_rest_pose_reproduces_file_positions() {
    let dir = fixture_dir();
    assert_rest_pose_reproduces_files(&dir.join("skeleton.xml"), &dir.join("muscles.xml"));
}

#[test]
fn reference_rest_pose_reproduces_file_positions() {
    let Some(dir) = snu_dir("reference_rest_pose_reproduces_file_positions") else { return };
    assert_rest_pose_reproduces_files(&dir.join("human.xml"), &dir.join("muscle284.xml"));
}

#[test]
fn fixture_pelvis_rests_upright_facing_x() {
    let model = load_fixture(BodyFilter::LowerBody);
    // Joint frame (0, 1, −0.02) in MASS ↦ (−0.02, 0, 1); orientation identity.
    assert_eq!(&model.qpos0[..7], &[-0.02, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
    assert_eq!(model.links[0].x_pj, Isometry3::identity());
    // Box half extents permuted by C: MASS (x, y, z) sizes ↦ (z, x, y).
    let ShapeKind::Box { half_extents } = model.links[0].shapes[0].kind else { panic!() };
    assert_eq!(half_extents, Vector3::new(0.15, 0.24, 0.12) / 2.0);
}

#[test]
fn reference_pelvis_rests_upright_facing_x() {
    let Some(dir) = snu_dir("reference_pelvis_rests_upright_facing_x") else { return };
    let model = load_snu_dir(dir, BodyFilter::LowerBody).unwrap();
    // Joint frame (0, 0.9809, −0.0308) in MASS ↦ (−0.0308, 0, 0.9809); orientation identity.
    assert_eq!(&model.qpos0[..7], &[-0.0308, 0.0, 0.9809, 1.0, 0.0, 0.0, 0.0]);
    assert_eq!(model.links[0].x_pj, Isometry3::identity());
    let ShapeKind::Box { half_extents } = model.links[0].shapes[0].kind else { panic!() };
    assert_eq!(half_extents, Vector3::new(0.1294, 0.2083, 0.1454) / 2.0);
}

#[test]
fn own_model_loads() {
    let model = BuiltinMass::SnuLower.load().unwrap();
    assert_eq!(model.links.len(), 7);
    assert_eq!(model.muscles.len(), 26);
    // 12 + 2·(8 + 3.5 + 1.2) kg; float summation only.
    assert!((model.total_mass() - 37.4).abs() < 1e-12);
    assert_eq!((model.nq, model.nv), (25, 20));
    // The feet's boxes touch the ground at rest: lowest corner at z = 0 (rounding only).
    let frames = rest_frames(&model);
    let lowest = model
        .contacts
        .iter()
        .map(|p| frames[p.link].transform_point(&p.local.into()).z)
        .fold(f64::INFINITY, f64::min);
    assert!(lowest.abs() < 1e-12, "{lowest}");
}

fn error_of(skeleton: &str) -> MassError {
    load_str(skeleton, "s.xml", None, BodyFilter::Full).unwrap_err()
}

const PELVIS: &str = r#"<Skeleton name="t">
<Node name="Pelvis" parent="None">
  <Body type="Box" mass="15.0" size="0.2 0.1 0.1">
    <Transformation linear="1 0 0 0 1 0 0 0 1" translation="0 1 0"/>
  </Body>
  <Joint type="Free">
    <Transformation linear="1 0 0 0 1 0 0 0 1" translation="0 1 0"/>
  </Joint>
</Node>
"#;

#[test]
fn errors_name_line_and_reason() {
    let e = error_of("<Skeleton><Node");
    assert!(matches!(e.kind, MassErrorKind::Xml(_)) && e.source_name == "s.xml");
    let e = error_of("<Muscle/>");
    assert!(matches!(e.kind, MassErrorKind::WrongRoot { .. }));
    assert_eq!(error_of("<Skeleton/>").kind, MassErrorKind::EmptySkeleton);

    let bad_mass = PELVIS.replace("mass=\"15.0\"", "mass=\"-1\"");
    let e = error_of(&(bad_mass + "</Skeleton>"));
    assert!(matches!(e.kind, MassErrorKind::OutOfRange { attribute: "mass", .. }));
    assert_eq!(e.line, 3);

    let reflection = PELVIS.replacen("1 0 0 0 1 0 0 0 1", "-1 0 0 0 1 0 0 0 1", 1);
    let e = error_of(&(reflection + "</Skeleton>"));
    assert!(matches!(e.kind, MassErrorKind::NotARotation { .. }), "{e}");
    assert_eq!(e.line, 4);
    let skew = PELVIS.replacen("1 0 0 0 1 0 0 0 1", "1 0.5 0 0 1 0 0 0 1", 1);
    assert!(matches!(error_of(&(skew + "</Skeleton>")).kind, MassErrorKind::NotARotation { .. }));

    let joint = PELVIS.replace("type=\"Free\"", "type=\"Hinge\"");
    let e = error_of(&(joint + "</Skeleton>"));
    assert_eq!(e.kind, MassErrorKind::UnknownJointType("Hinge".into()));
    assert_eq!(e.line, 6);
    let e = error_of(&(PELVIS.replace("size=\"0.2 0.1 0.1\"", "size=\"0.2 0.1\"") + "</Skeleton>"));
    assert!(matches!(e.kind, MassErrorKind::BadNumber { attribute: "size", .. }));
    let e = error_of(&(PELVIS.replace("translation=\"0 1 0\"", "translation=\"0 nan 0\"") + "</Skeleton>"));
    assert!(matches!(e.kind, MassErrorKind::BadNumber { attribute: "translation", .. }));

    let child = |parent: &str, extra: &str| {
        format!(
            "{PELVIS}<Node name=\"Femur\" parent=\"{parent}\">\n<Body type=\"Box\" mass=\"1\" \
             size=\"0.1 0.4 0.1\"><Transformation linear=\"1 0 0 0 1 0 0 0 1\" \
             translation=\"0 0.7 0\"/></Body>\n<Joint {extra}><Transformation \
             linear=\"1 0 0 0 1 0 0 0 1\" translation=\"0 0.9 0\"/></Joint></Node></Skeleton>"
        )
    };
    let e = error_of(&child("Spine", "type=\"Ball\""));
    assert!(matches!(e.kind, MassErrorKind::UnknownParent { .. }));
    assert_eq!(e.line, 10);
    let e = error_of(&child("Pelvis", "type=\"Free\""));
    assert_eq!(e.kind, MassErrorKind::FreeJointNotRoot("Femur".into()));
    let e = error_of(&child("Pelvis", "type=\"Revolute\""));
    assert_eq!(e.kind, MassErrorKind::BadAxis("Femur".into()));
    let e = error_of(&child("Pelvis", "type=\"Revolute\" axis=\"0 0 0\""));
    assert_eq!(e.kind, MassErrorKind::BadAxis("Femur".into()));
    let ok = child("Pelvis", "type=\"Revolute\" axis=\"1 0 0\" lower=\"-1\" upper=\"1\"");
    let model = load_str(&ok, "s.xml", None, BodyFilter::Full).unwrap();
    assert_eq!(model.links[1].joint.range, Some((-1.0, 1.0)));

    let muscles = |body: &str| {
        format!(
            "<Muscle>\n<Unit name=\"m\" f0=\"100\" lm=\"1\" lt=\"0.2\" pen_angle=\"0\" lmax=\"-0.1\">\n\
             <Waypoint body=\"Pelvis\" p=\"0 1 0\"/>\n<Waypoint body=\"{body}\" p=\"0 0.8 0\"/>\n\
             </Unit></Muscle>"
        )
    };
    let load = |m: &str| load_str(&ok, "s.xml", Some((m, "m.xml")), BodyFilter::Full);
    assert_eq!(load(&muscles("Femur")).unwrap().muscles.len(), 1);
    let e = load(&muscles("Tibia")).unwrap_err();
    assert_eq!((e.source_name.as_str(), e.line), ("m.xml", 4));
    assert_eq!(e.kind, MassErrorKind::UnknownBody("Tibia".into()));
    let e = load(&muscles("Femur").replace("f0=\"100\"", "f0=\"0\"")).unwrap_err();
    assert!(matches!(e.kind, MassErrorKind::OutOfRange { attribute: "f0", .. }));
    let one_point = "<Muscle><Unit name=\"m\" f0=\"1\" lm=\"1\" lt=\"0\" pen_angle=\"0\" lmax=\"0\">\
                     <Waypoint body=\"Pelvis\" p=\"0 1 0\"/></Unit></Muscle>";
    assert_eq!(load(one_point).unwrap_err().kind, MassErrorKind::TooFewWaypoints("m".into()));

    let e = load_files("/nonexistent/h.xml", None, BodyFilter::Full).unwrap_err();
    assert!(matches!(e.kind, MassErrorKind::Io(_)) && e.source_name == "/nonexistent/h.xml");
}

#[test]
fn lower_body_filter_orphans_are_errors() {
    // A skeleton whose kept node hangs from a filtered-out one.
    let text = format!(
        "{PELVIS}<Node name=\"Spine\" parent=\"Pelvis\"><Body type=\"Box\" mass=\"1\" size=\"0.1 0.1 0.1\">\
         <Transformation linear=\"1 0 0 0 1 0 0 0 1\" translation=\"0 1.2 0\"/></Body><Joint type=\"Ball\">\
         <Transformation linear=\"1 0 0 0 1 0 0 0 1\" translation=\"0 1.1 0\"/></Joint></Node>\n\
         <Node name=\"FemurR\" parent=\"Spine\"><Body type=\"Box\" mass=\"1\" size=\"0.1 0.1 0.1\">\
         <Transformation linear=\"1 0 0 0 1 0 0 0 1\" translation=\"0 1.2 0\"/></Body><Joint type=\"Ball\">\
         <Transformation linear=\"1 0 0 0 1 0 0 0 1\" translation=\"0 1.1 0\"/></Joint></Node></Skeleton>"
    );
    let e = load_str(&text, "s.xml", None, BodyFilter::LowerBody).unwrap_err();
    assert!(matches!(e.kind, MassErrorKind::OrphanedNode { .. }), "{e}");
}
