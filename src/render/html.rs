//! The 3-D viewer: a recorded trajectory written as one self-contained HTML page that plays it
//! with three.js (vendored in `assets/three/`, see its README). The page needs no network and
//! no server: the library, the viewer (`viewer.js`) and the trajectory are all inside it.
//!
//! The trajectory is a JSON object (format in `docs/rendering.md`): the model's shapes per
//! body, the muscles' via points, and per episode and frame every body's world pose
//! (position and unit quaternion) as little-endian float32, the accumulated return (float32)
//! and the muscles' activations (u8). Precision: float32 keeps 24 significant bits, so a
//! position within 100 m of the origin is stored to 8 µm and a quaternion component to 6·10⁻⁸;
//! an activation α ∈ [0, 1] is stored as round(255·α), to ±0.002.

use std::path::Path;

use base64::engine::general_purpose::STANDARD as BASE64;
use base64::Engine;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::error::RenderError;
use super::trajectory::RecordedTrajectory;
use crate::sim::kinematics::{forward_kinematics, Kinematics};
use crate::sim::model::{Model, ShapeKind};

const THREE_CORE: &str = include_str!("../../assets/three/three.core.min.js");
const THREE_MODULE: &str = include_str!("../../assets/three/three.module.min.js");
const ORBIT_CONTROLS: &str = include_str!("../../assets/three/OrbitControls.js");
const TEMPLATE: &str = include_str!("viewer.html");
const VIEWER: &str = include_str!("viewer.js");
/// The one relative import of three's module build, renamed to a bare specifier of the import
/// map (a `data:` module cannot resolve relative paths).
const CORE_IMPORT: (&str, &str) = ("from\"./three.core.min.js\"", "from\"three/core\"");

/// Format tag of the embedded trajectory.
pub const FORMAT: &str = "shac-trajectory/1";

/// Body colours: the root's first, then one per limb (sRGB, `#rrggbb`).
const PALETTE: [&str; 8] = ["#4a6fa5", "#e8833a", "#3fa34d", "#d64545", "#8e6cc8", "#2a9d8f", "#d4a017", "#d36ba6"];

/// What the page says about the trajectory.
#[derive(Clone, Debug)]
pub struct PageInfo<'a> {
    /// The task's name.
    pub task: &'a str,
    /// The run's name (its folder).
    pub run: &'a str,
    /// Whether the camera follows the root at first (the page has a switch).
    pub follow_root: bool,
}

#[derive(Serialize)]
struct TrajectoryJson<'a> {
    format: &'static str,
    task: &'a str,
    run: &'a str,
    dt: f64,
    frames: usize,
    episodes: usize,
    spacing: f64,
    radius: f64,
    follow_root: bool,
    bodies: Vec<BodyJson>,
    muscles: Vec<MuscleJson>,
    steps: Vec<usize>,
    terminated: Vec<bool>,
    poses: String,
    returns: String,
    activations: String,
}

#[derive(Serialize)]
struct BodyJson {
    name: String,
    shapes: Vec<ShapeJson>,
}

#[derive(Serialize)]
struct ShapeJson {
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    radius: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    half_length: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    half_extents: Option<[f64; 3]>,
    pos: [f64; 3],
    quat: [f64; 4],
    colour: &'static str,
}

#[derive(Serialize)]
struct MuscleJson {
    name: String,
    /// Via points, origin first: [body, x, y, z] with (x, y, z) in the body's frame (m).
    path: Vec<(usize, f64, f64, f64)>,
}

/// The links drawn as bodies: the root, and every link with a shape or a muscle via point.
/// Returns them in model order and, per link, its body index.
fn drawn_links(model: &Model) -> (Vec<usize>, Vec<Option<usize>>) {
    let mut used = vec![false; model.links.len()];
    for (i, link) in model.links.iter().enumerate() {
        used[i] = i == 0 || !link.shapes.is_empty();
    }
    for via in model.muscles.iter().flat_map(|m| &m.path) {
        used[via.link] = true;
    }
    let links: Vec<usize> = (0..model.links.len()).filter(|&i| used[i]).collect();
    let mut body = vec![None; model.links.len()];
    for (b, &i) in links.iter().enumerate() {
        body[i] = Some(b);
    }
    (links, body)
}

/// Each link's colour index: a link continues its parent's colour when it is the parent's only
/// child (one limb, or the links of one multi-joint body), and starts a new colour where the
/// tree branches (each leg and arm of its own colour); the root has colour 0.
fn limb_colours(model: &Model) -> Vec<usize> {
    let mut children = vec![0usize; model.links.len()];
    for p in model.links.iter().filter_map(|l| l.parent) {
        children[p] += 1;
    }
    let mut colour = vec![0; model.links.len()];
    let mut next = 1;
    for (i, link) in model.links.iter().enumerate() {
        if let Some(p) = link.parent {
            colour[i] = if children[p] == 1 {
                colour[p]
            } else {
                next += 1;
                next - 1
            };
        }
    }
    colour
}

/// (w, x, y, z) of a rotation matrix, with w ≥ 0.
fn quaternion(rot: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*rot));
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// The shapes of the drawn links, with their colours.
fn bodies(model: &Model, links: &[usize]) -> Vec<BodyJson> {
    let colours = limb_colours(model);
    links
        .iter()
        .map(|&i| {
            let link = &model.links[i];
            let colour = PALETTE[colours[i] % PALETTE.len()];
            let shapes = link
                .shapes
                .iter()
                .map(|shape| {
                    let (kind, radius, half_length, half_extents) = match shape.kind {
                        ShapeKind::Sphere { radius } => ("sphere", Some(radius), None, None),
                        ShapeKind::Capsule { radius, half_length } => ("capsule", Some(radius), Some(half_length), None),
                        ShapeKind::Box { half_extents: h } => ("box", None, None, Some([h.x, h.y, h.z])),
                    };
                    let t = shape.pose.translation.vector;
                    let r = shape.pose.rotation;
                    let s = if r.w < 0.0 { -1.0 } else { 1.0 };
                    ShapeJson { kind, radius, half_length, half_extents, pos: [t.x, t.y, t.z], quat: [s * r.w, s * r.i, s * r.j, s * r.k], colour }
                })
                .collect();
            BodyJson { name: link.name.clone(), shapes }
        })
        .collect()
}

/// The model's extent at one configuration, about the root origin (m): the radius of its
/// footprint in the ground plane and of its bounding sphere, over the shapes' bounding spheres.
fn extent(model: &Model, kin: &Kinematics<f64>) -> (f64, f64) {
    let root = kin.pose[0].pos;
    let (mut footprint, mut sphere): (f64, f64) = (0.1, 0.1);
    for (i, link) in model.links.iter().enumerate() {
        for shape in &link.shapes {
            let centre = kin.pose[i].transform_point(&shape.pose.translation.vector) - root;
            let r = match shape.kind {
                ShapeKind::Sphere { radius } => radius,
                ShapeKind::Capsule { radius, half_length } => radius + half_length,
                ShapeKind::Box { half_extents } => half_extents.norm(),
            };
            footprint = footprint.max(Vector3::new(centre.x, centre.y, 0.0).norm() + r);
            sphere = sphere.max(centre.norm() + r);
        }
    }
    (footprint, sphere)
}

/// The page for `trajectory` on `model`: the template with the import map, the trajectory and
/// the viewer filled in.
pub fn page(model: &Model, trajectory: &RecordedTrajectory, info: &PageInfo) -> Result<String, RenderError> {
    let frames = trajectory.frames();
    if frames == 0 {
        return Err(RenderError::Empty);
    }
    let (links, body_of) = drawn_links(model);
    let mut kin = Kinematics::<f64>::new(model);
    let mut poses = Vec::with_capacity(trajectory.episodes.len() * frames * links.len() * 28);
    let (mut spacing, mut radius): (f64, f64) = (0.0, 0.0);
    for (episode, recorded) in trajectory.episodes.iter().enumerate() {
        for (frame, q) in recorded.configurations.iter().enumerate() {
            if q.iter().any(|v| !v.is_finite()) {
                return Err(RenderError::NonFinite { episode, frame });
            }
            forward_kinematics(model, q, &mut kin).map_err(|source| RenderError::State { episode, frame, source })?;
            if frame == 0 {
                let (footprint, sphere) = extent(model, &kin);
                spacing = spacing.max(2.0 * footprint + 0.5);
                radius = radius.max(sphere);
            }
            for &i in &links {
                let x = &kin.pose[i];
                let pose = [x.pos.x, x.pos.y, x.pos.z].into_iter().chain(quaternion(&x.rot));
                poses.extend(pose.flat_map(|v| (v as f32).to_le_bytes()));
            }
        }
    }
    let returns: Vec<u8> = trajectory.episodes.iter().flat_map(|e| &e.returns).flat_map(|&r| (r as f32).to_le_bytes()).collect();
    let activations: Vec<u8> = trajectory
        .episodes
        .iter()
        .flat_map(|e| e.activations.iter().flatten())
        .map(|&a| (a.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let muscles = model
        .muscles
        .iter()
        .map(|m| MuscleJson {
            name: m.name.clone(),
            path: m.path.iter().filter_map(|v| body_of[v.link].map(|b| (b, v.local.x, v.local.y, v.local.z))).collect(),
        })
        .collect();
    let json = TrajectoryJson {
        format: FORMAT,
        task: info.task,
        run: info.run,
        dt: trajectory.control_step,
        frames,
        episodes: trajectory.episodes.len(),
        spacing,
        radius,
        follow_root: info.follow_root,
        bodies: bodies(model, &links),
        muscles,
        steps: trajectory.episodes.iter().map(|e| e.steps).collect(),
        terminated: trajectory.episodes.iter().map(|e| e.terminated).collect(),
        poses: BASE64.encode(&poses),
        returns: BASE64.encode(&returns),
        activations: BASE64.encode(&activations),
    };
    // The JSON sits inside <script>: "</" must not end it ("<\/" is the same JSON string).
    let trajectory_json = serde_json::to_string(&json).expect("plain data serialises").replace("</", "<\\/");
    let title = html_escape(&format!("{} · {}", info.task, info.run));
    Ok(fill(TEMPLATE, &[("TITLE", &title), ("IMPORTMAP", &import_map()), ("TRAJECTORY", &trajectory_json), ("VIEWER", VIEWER)]))
}

/// Writes [`page`] to `out`; returns its size in bytes.
pub fn write_html(model: &Model, trajectory: &RecordedTrajectory, info: &PageInfo, out: &Path) -> Result<usize, RenderError> {
    let html = page(model, trajectory, info)?;
    std::fs::write(out, &html).map_err(|e| RenderError::Write { path: out.to_path_buf(), reason: e.to_string() })?;
    Ok(html.len())
}

/// The import map: three's core and module builds and OrbitControls as `data:` URLs.
fn import_map() -> String {
    let module = THREE_MODULE.replace(CORE_IMPORT.0, CORE_IMPORT.1);
    let url = |js: &str| format!("data:text/javascript;base64,{}", BASE64.encode(js));
    serde_json::json!({ "imports": {
        "three/core": url(THREE_CORE),
        "three": url(&module),
        "three/addons/controls/OrbitControls.js": url(ORBIT_CONTROLS),
    }})
    .to_string()
}

/// `template` with each `{{KEY}}` replaced by its value, in one pass (a value that contains a
/// placeholder is not expanded again).
fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let mut out = String::with_capacity(template.len() + values.iter().map(|v| v.1.len()).sum::<usize>());
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        let end = rest[start..].find("}}").map(|e| start + e + 2);
        let key = end.map(|e| &rest[start + 2..e - 2]);
        match (end, values.iter().find(|(k, _)| Some(*k) == key)) {
            (Some(e), Some((_, v))) => {
                out.push_str(&rest[..start]);
                out.push_str(v);
                rest = &rest[e..];
            }
            _ => {
                out.push_str(&rest[..start + 2]);
                rest = &rest[start + 2..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// Text made safe for HTML element content.
fn html_escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::trajectory::RecordedEpisode;

    /// A two-frame, two-episode cart-pole trajectory.
    fn cartpole_trajectory() -> RecordedTrajectory {
        let episode = |x: f64| RecordedEpisode {
            configurations: vec![vec![0.0, 0.0], vec![x, 0.5]],
            returns: vec![0.0, 1.5],
            activations: vec![vec![], vec![]],
            steps: 1,
            terminated: false,
        };
        RecordedTrajectory { episodes: vec![episode(0.1), episode(-0.1)], control_step: 1.0 / 60.0 }
    }

    fn embedded_json(html: &str) -> serde_json::Value {
        let start = html.find("id=\"shac-trajectory\">").unwrap() + "id=\"shac-trajectory\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        serde_json::from_str(&html[start..end]).unwrap()
    }

    /// The page embeds the library and the viewer, and no placeholder or network address is
    /// left; the rewritten core import exists in the vendored module build.
    #[test]
    fn page_is_self_contained() {
        assert!(THREE_MODULE.contains(CORE_IMPORT.0), "three.module.min.js no longer imports {}", CORE_IMPORT.0);
        for (name, js) in [("three.core", THREE_CORE), ("three.module", THREE_MODULE), ("OrbitControls", ORBIT_CONTROLS), ("viewer", VIEWER)] {
            assert!(!js.contains("</script"), "{name} would end its <script> element");
        }
        let model = crate::sim::mjcf::BuiltinModel::Cartpole.load().unwrap();
        let info = PageInfo { task: "cartpole", run: "a<b>", follow_root: false };
        let html = page(&model, &cartpole_trajectory(), &info).unwrap();
        assert!(!html.contains("{{"), "a placeholder was left");
        assert!(!html.contains("http://") && !html.contains("https://"), "the page refers to the network");
        assert!(html.contains("<title>cartpole · a&lt;b&gt;</title>"));
    }

    /// The embedded poses are the forward kinematics of the configurations, in float32.
    #[test]
    fn poses_are_the_links_world_poses() {
        let model = crate::sim::mjcf::BuiltinModel::Cartpole.load().unwrap();
        let trajectory = cartpole_trajectory();
        let info = PageInfo { task: "cartpole", run: "r", follow_root: false };
        let json = embedded_json(&page(&model, &trajectory, &info).unwrap());
        assert_eq!(json["format"], FORMAT);
        assert_eq!(json["frames"], 2);
        assert_eq!(json["episodes"], 2);
        let bodies = json["bodies"].as_array().unwrap().len();
        assert_eq!(bodies, 2, "cart and pole");
        let bytes = BASE64.decode(json["poses"].as_str().unwrap()).unwrap();
        let poses: Vec<f32> = bytes.chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(poses.len(), 2 * 2 * bodies * 7);
        let mut kin = Kinematics::<f64>::new(&model);
        for (e, episode) in trajectory.episodes.iter().enumerate() {
            for (f, q) in episode.configurations.iter().enumerate() {
                forward_kinematics(&model, q, &mut kin).unwrap();
                for b in 0..bodies {
                    let at = ((e * 2 + f) * bodies + b) * 7;
                    let want = [kin.pose[b].pos.x, kin.pose[b].pos.y, kin.pose[b].pos.z].into_iter().chain(quaternion(&kin.pose[b].rot));
                    for (k, w) in want.enumerate() {
                        assert!((poses[at + k] as f64 - w).abs() < 1e-6, "episode {e} frame {f} body {b} [{k}]");
                    }
                }
            }
        }
        let returns = BASE64.decode(json["returns"].as_str().unwrap()).unwrap();
        assert_eq!(returns.len(), 2 * 2 * 4);
        assert_eq!(f32::from_le_bytes(returns[4..8].try_into().unwrap()), 1.5);
    }

    /// Rotation matrix → quaternion round trip, sign fixed by w ≥ 0.
    #[test]
    fn quaternion_of_a_rotation() {
        let q = UnitQuaternion::from_euler_angles(0.3, -1.2, 2.9);
        let got = quaternion(q.to_rotation_matrix().matrix());
        let s = q.w.signum();
        for (g, w) in got.iter().zip([s * q.w, s * q.i, s * q.j, s * q.k]) {
            assert!((g - w).abs() < 1e-12);
        }
        assert!(got[0] >= 0.0);
    }

    /// Each leg of the Ant gets its own colour, and a leg's links share theirs.
    #[test]
    fn ant_legs_have_their_own_colours() {
        let model = crate::sim::mjcf::BuiltinModel::Ant.load().unwrap();
        let colours = limb_colours(&model);
        let roots: Vec<usize> = (0..model.links.len()).filter(|&i| model.links[i].parent == Some(0)).collect();
        assert_eq!(roots.len(), 4);
        let mut legs: Vec<usize> = roots.iter().map(|&i| colours[i]).collect();
        legs.dedup();
        assert_eq!(legs.len(), 4);
        for (i, link) in model.links.iter().enumerate().skip(1) {
            if let Some(p) = link.parent.filter(|&p| p != 0) {
                assert_eq!(colours[i], colours[p], "link {i} ({})", link.name);
            }
        }
    }

    /// Placeholders are filled once: a value containing a placeholder is left as it is.
    #[test]
    fn fill_is_one_pass() {
        assert_eq!(fill("a{{X}}b{{Y}}c{{Z}}", &[("X", "{{Y}}"), ("Y", "2")]), "a{{Y}}b2c{{Z}}");
    }
}
