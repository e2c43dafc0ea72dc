//! The MJCF loader: random mutations of valid files never panic, and whatever loads is a
//! well-formed model.

use proptest::prelude::*;
use shac::sim::mjcf::load_str;
use shac::sim::model::Model;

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
    <body name="torso" pos="0 0 1" quat="1 0 0 0.1">
      <freejoint name="root"/>
      <geom type="sphere" size="0.2"/>
      <geom type="cylinder" size="0.05 0.1" pos="0.2 0 0" euler="0 90 0"/>
      <body name="thigh" pos="0.1 0 -0.2" childclass="leg">
        <joint name="hip_x" axis="1 0 0"/>
        <joint name="hip_y" axis="0 1 0" pos="0 0 0.05"/>
        <geom fromto="0 0 0 0 0.1 -0.4"/>
        <body name="shin" pos="0 0.1 -0.4" axisangle="1 0 0 10">
          <joint name="knee" type="slide" axis="0 0 1" range="-0.1 0.1"/>
          <geom class="foot" pos="0 0 -0.3" xyaxes="0 1 0 -1 0 0"/>
          <body name="toe" pos="0 0 -0.35" zaxis="1 0 1">
            <joint name="toe_ball" type="ball" limited="false"/>
            <inertial pos="0 0 0.01" mass="0.5" fullinertia="0.01 0.02 0.03 0.001 0 0.002"/>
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
  <actuator>
    <motor joint="hip_x" gear="100"/>
    <general joint="knee" gear="50" gainprm="2"/>
  </actuator>
</mujoco>
"#;

/// Fragments that stress the parser when spliced in anywhere.
const TOKENS: &[&str] = &[
    "<", ">", "/>", "\"", "=", " ", "-", "0", "1e400", "nan", "inf", "-1", "0 0 0 0", "1 2",
    "<body>", "</body>", "<joint/>", "<freejoint/>", "<geom/>", "<inertial/>", "<default>",
    "</default>", " class=\"leg\"", " class=\"none\"", " childclass=\"foot\"", " type=\"free\"",
    " type=\"ball\"", " type=\"box\"", " type=\"plane\"", " fromto=\"0 0 0 0 0 0\"", " size=\"0\"",
    " quat=\"0 0 0 0\"", " euler=\"1 2 3\"", " range=\"5 -5\"", " limited=\"true\"", " mass=\"-1\"",
    " joint=\"knee\"", " gear=\"\"", "<!--", "-->", "&amp;", "&bad;", " pos=\"1e308 1e308 1e308\"",
];

/// One edit of the text: delete a span, insert a token, or duplicate a span.
#[derive(Clone, Debug)]
enum Edit {
    Delete { at: usize, len: usize },
    Insert { at: usize, token: usize },
    Duplicate { at: usize, len: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (0..FEATURES.len(), 1usize..40).prop_map(|(at, len)| Edit::Delete { at, len }),
        (0..FEATURES.len(), 0..TOKENS.len()).prop_map(|(at, token)| Edit::Insert { at, token }),
        (0..FEATURES.len(), 1usize..200).prop_map(|(at, len)| Edit::Duplicate { at, len }),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut s = text.to_string();
    for e in edits {
        match *e {
            Edit::Delete { at, len } => {
                let at = at.min(s.len());
                let end = (at + len).min(s.len());
                s.replace_range(at..end, "");
            }
            Edit::Insert { at, token } => s.insert_str(at.min(s.len()), TOKENS[token]),
            Edit::Duplicate { at, len } => {
                let at = at.min(s.len());
                let span = s[at..(at + len).min(s.len())].to_string();
                s.insert_str(at, &span);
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
        prop_assert!(l.parent.is_none_or(|p| p < i), "parent after child at link {}", i);
        prop_assert_eq!((l.joint.q_start, l.joint.v_start), (q, v));
        q += l.joint.kind.nq();
        v += l.joint.kind.nv();
        prop_assert!(l.inertia.mass.is_finite() && l.inertia.mass >= 0.0);
        prop_assert!(l.inertia.inertia.iter().chain(l.inertia.com.iter()).all(|x| x.is_finite()));
        prop_assert!(l.x_pj.to_homogeneous().iter().all(|x| x.is_finite()));
        prop_assert!((l.joint.axis.norm() - 1.0).abs() < 1e-12);
    }
    prop_assert_eq!((q, v), (m.nq, m.nv));
    for a in &m.actuators {
        prop_assert!(a.dof < m.nv);
    }
    for c in &m.contacts {
        prop_assert!(c.link < m.links.len());
    }
    Ok(())
}

#[test]
fn the_features_file_loads() {
    let m = load_str(FEATURES, "features").unwrap();
    assert_eq!(m.links.len(), 6);
    assert_eq!((m.nq, m.nv), (7 + 2 + 1 + 4 + 1, 6 + 2 + 1 + 3 + 1));
    assert_eq!(m.actuators.len(), 2);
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
