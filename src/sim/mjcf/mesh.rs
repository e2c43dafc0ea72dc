//! `<asset><mesh>`: triangle meshes read from STL or OBJ files (or given inline), and their
//! volume, centre of mass and inertia exactly as MuJoCo's compiler computes them
//! (`mjCMesh::Process`, `ComputeVolume`, `ComputeSurfaceArea` and `ComputeInertia` in MuJoCo's
//! src/user/user_mesh.cc; the MJCF reference, "asset/mesh" and its `inertia` attribute).
//!
//! # The computation
//! The vertices (single precision in the file, as MuJoCo stores them) are transformed to
//! double precision: v ← scale ∘ R(refquat)ᵀ (v − refpos); a scale with a negative product
//! reverses every face's winding. With c_f, n_f, A_f each face's centroid, unit normal and area
//! and p̄ = Σ A_f c_f / Σ A_f the area-weighted face centroid, each face spans the pyramid
//! (p̄, face) of signed volume V_f = (c_f − p̄)·n_f A_f / 3 (`legacy`: |V_f|). Then
//! - volume V = Σ V_f and centre of mass c = Σ V_f (¾ c_f + ¼ p̄) / V (`shell`: area
//!   A = Σ A_f and c = Σ A_f (¾ c_f + ¼ p̄) / A);
//! - about c, with D, E, F the face's corners relative to c and w_f = (c_f − c)·n_f A_f / 3
//!   (`legacy`: |w_f|; `shell`: w_f = A_f), the products Pᵢⱼ = Σ w_f / C ·
//!   [2(DᵢDⱼ + EᵢEⱼ + FᵢFⱼ) + DᵢEⱼ + DⱼEᵢ + DᵢFⱼ + DⱼFᵢ + EᵢFⱼ + EⱼFᵢ] (C = 20, shell 12), the
//!   inertia per unit density J = [[P₁₁+P₂₂, −P₀₁, −P₀₂], …], and the volume is recomputed as
//!   Σ w_f (this second sum, about c rather than p̄, is the V MuJoCo uses for the mass).
//!
//! The mesh frame is then (c, q) with q the principal axes of J as MuJoCo's Jacobi solver finds
//! them (`inertia::mujoco_principal_axes`, eigenvalues e₀ ≥ e₁ ≥ e₂), and its equivalent
//! inertia box has half-sizes bᵢ = ½·√(6(eⱼ + eₖ − eᵢ)/V). A geom of density ρ (kg/m³, or kg/m²
//! for a shell) has mass m = ρV and, in the geom frame composed with the mesh frame (centre at
//! pos + R(quat)·c, axes R(quat)·R(q)), principal moments m(bⱼ² + bₖ²)/3 = m·eᵢ/V.
//!
//! Checked as MuJoCo does: at least 4 vertices, face indices in range, total face area at least
//! mjMINVAL, volume (or area) at least mjMINVAL (negative: misoriented faces), positive
//! principal moments obeying A + B ≥ C (relative tolerance 1e-6, absolute 1e-9), and for
//! `exact` no two faces sharing a directed edge (inconsistent orientation).
//!
//! # Files
//! - STL: binary (MuJoCo's reader: 1 to 200 000 faces, size exactly 84 + 50·faces, coordinates
//!   at most 2³⁰), and ASCII, which MuJoCo refuses but this loader reads (docs/deviations.md).
//! - OBJ: as MuJoCo's decoder (tinyobjloader), only the faces of the first object or group;
//!   polygons are split into triangles, which matches MuJoCo's split only for planar convex
//!   polygons (any split of one gives the same integrals), so other polygons are refused.
//! - MuJoCo's own `.msh` format, `builtin` meshes, `inertia="convex"` (it needs the convex
//!   hull) and meshes with vertices but no faces (MuJoCo takes their hull) are refused.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use roxmltree::Node;

use super::attrs::{Element, Reader, MAIN_CLASS};
use super::error::{MjcfError, MjcfErrorKind};
use crate::sim::fluid::MJ_MINVAL;

/// How a mesh's mass is distributed (`<mesh inertia>`; `convex` is refused).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MeshInertia {
    /// MuJoCo's default: every pyramid counts positively (overcounts concave meshes).
    Legacy,
    /// Signed pyramids: exact for a closed, consistently oriented mesh.
    Exact,
    /// Mass on the surface (uniform surface density).
    Shell,
}

/// A mesh's mass properties per unit density, in the frame of its (transformed) vertices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MeshMass {
    /// V (m³), or the area A (m²) of a shell.
    pub measure: f64,
    /// Centre of mass c.
    pub com: Vector3<f64>,
    /// J, the inertia about c per unit density (kg·m² per kg/m³, or per kg/m² for a shell).
    pub inertia: Matrix3<f64>,
}

impl MeshMass {
    /// The mesh frame's rotation (MuJoCo's `mesh_quat`) and the principal moments per unit mass
    /// along its axes, through the equivalent inertia box as MuJoCo's compiler computes them
    /// (module docs): (q, (b₁² + b₂², b₀² + b₂², b₀² + b₁²)/3).
    pub fn principal_frame(&self) -> (UnitQuaternion<f64>, Vector3<f64>) {
        let (e, q) = super::inertia::mujoco_principal_axes(&self.inertia);
        let v = self.measure;
        let b = Vector3::new(
            0.5 * (6.0 * (e[1] + e[2] - e[0]) / v).sqrt(),
            0.5 * (6.0 * (e[0] + e[2] - e[1]) / v).sqrt(),
            0.5 * (6.0 * (e[0] + e[1] - e[2]) / v).sqrt(),
        );
        let per_mass = Vector3::new(b.y * b.y + b.z * b.z, b.x * b.x + b.z * b.z, b.x * b.x + b.y * b.y) / 3.0;
        (q, per_mass)
    }
}

/// Centroid and area of triangle (a, b, c), and its unit normal (b − a) × (c − a) / ‖·‖;
/// MuJoCo's `triangle`: a face whose ‖(b − a) × (c − a)‖ is below mjMINVAL has area 0.
fn triangle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>, f64) {
    let center = Vector3::new((a.x + b.x + c.x) / 3.0, (a.y + b.y + c.y) / 3.0, (a.z + b.z + c.z) / 3.0);
    let n = (b - a).cross(&(c - a));
    let len = n.norm();
    if len < MJ_MINVAL {
        return (center, n, 0.0);
    }
    (center, n / len, 0.5 * len)
}

/// Volume (or area), centre of mass and inertia per unit density of the mesh with vertices
/// `v` (already transformed) and faces `faces` (module docs). Errors say what MuJoCo's compiler
/// would refuse.
pub(crate) fn mesh_mass(v: &[Vector3<f64>], faces: &[[usize; 3]], mode: MeshInertia) -> Result<MeshMass, String> {
    if v.len() < 4 {
        return Err("at least 4 vertices required".into());
    }
    if let Some((i, _)) = faces.iter().enumerate().find(|(_, f)| f.iter().any(|&k| k >= v.len())) {
        return Err(format!("face {i} names a vertex that does not exist"));
    }
    let tri = |f: &[usize; 3]| triangle(&v[f[0]], &v[f[1]], &v[f[2]]);
    // Area-weighted centroid of the faces, p̄.
    let (mut p_bar, mut area) = (Vector3::zeros(), 0.0);
    for f in faces {
        let (c, _, a) = tri(f);
        p_bar += a * c;
        area += a;
    }
    if area < MJ_MINVAL {
        return Err("mesh surface area is too small".into());
    }
    p_bar /= area;
    // Centre of mass of the union of pyramids (p̄, face), or of the surface.
    let (mut com, mut total) = (Vector3::zeros(), 0.0);
    for f in faces {
        let (c, n, a) = tri(f);
        let w = match mode {
            MeshInertia::Shell => a,
            MeshInertia::Exact => (c - p_bar).dot(&n) * a / 3.0,
            MeshInertia::Legacy => ((c - p_bar).dot(&n) * a / 3.0).abs(),
        };
        total += w;
        com += w * (c * 3.0 / 4.0 + p_bar / 4.0);
    }
    if total < MJ_MINVAL {
        return Err(match (mode, total < 0.0) {
            (MeshInertia::Shell, _) => "mesh surface area is too small".into(),
            (_, true) => "mesh volume is negative (misoriented triangles)".into(),
            (_, false) => "mesh volume is too small (try inertia=\"shell\")".into(),
        });
    }
    com /= total;
    // Products of inertia about the centre of mass.
    let (mut p, mut measure) = ([[0.0; 3]; 3], 0.0);
    let divisor = if mode == MeshInertia::Shell { 12.0 } else { 20.0 };
    for f in faces {
        let (d, e, g) = (v[f[0]] - com, v[f[1]] - com, v[f[2]] - com);
        let (c, n, a) = triangle(&d, &e, &g);
        let w = match mode {
            MeshInertia::Shell => a,
            MeshInertia::Exact => c.dot(&n) * a / 3.0,
            MeshInertia::Legacy => (c.dot(&n) * a / 3.0).abs(),
        };
        measure += w;
        for (i, j) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)] {
            p[i][j] += w / divisor
                * (2.0 * (d[i] * d[j] + e[i] * e[j] + g[i] * g[j])
                    + d[i] * e[j]
                    + d[j] * e[i]
                    + d[i] * g[j]
                    + d[j] * g[i]
                    + e[i] * g[j]
                    + e[j] * g[i]);
        }
    }
    let inertia = Matrix3::new(
        p[1][1] + p[2][2], -p[0][1], -p[0][2],
        -p[0][1], p[0][0] + p[2][2], -p[1][2],
        -p[0][2], -p[1][2], p[0][0] + p[1][1],
    );
    let e = nalgebra::SymmetricEigen::new(inertia).eigenvalues;
    if e.iter().any(|&x| x <= 0.0) {
        return Err("eigenvalue of mesh inertia must be positive".into());
    }
    let (rtol, atol) = (1e-6, 1e-9);
    if (0..3).any(|k| e[(k + 1) % 3] + e[(k + 2) % 3] < e[k] * (1.0 - rtol) - atol) {
        return Err("eigenvalues of mesh inertia violate A + B >= C".into());
    }
    Ok(MeshMass { measure, com, inertia })
}

/// MuJoCo's check for `inertia="exact"`: no directed edge is used twice among the faces of
/// area above √mjMINVAL (in the file's coordinates). Returns the offending edge (1-based).
fn inconsistent_edge(v: &[Vector3<f64>], faces: &[[usize; 3]]) -> Option<(usize, usize)> {
    let mut edges: Vec<(usize, usize)> = faces
        .iter()
        .filter(|f| triangle(&v[f[0]], &v[f[1]], &v[f[2]]).2 > MJ_MINVAL.sqrt())
        .flat_map(|f| [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])])
        .collect();
    edges.sort_unstable();
    edges.windows(2).find(|w| w[0] == w[1]).map(|w| (w[0].0 + 1, w[0].1 + 1))
}

/// A mesh as read: single-precision vertices and triangles.
struct RawMesh {
    vertices: Vec<[f32; 3]>,
    faces: Vec<[usize; 3]>,
}

/// Reads a binary STL as MuJoCo's decoder does, or an ASCII STL (`stl_io`).
fn read_stl(bytes: &[u8]) -> Result<RawMesh, String> {
    let count = bytes.get(80..84).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    let binary = matches!(count, Some(n) if n >= 1 && bytes.len() == 84 + 50 * n);
    let mut data = bytes.to_vec();
    if binary {
        if count > Some(200_000) {
            return Err("an STL file has at most 200000 faces (MuJoCo's limit)".into());
        }
        // The 80-byte header is free text; blank it so that one starting with "solid " is not
        // taken for ASCII.
        data[..80].fill(0);
    }
    let mesh = stl_io::read_stl(&mut std::io::Cursor::new(data)).map_err(|e| {
        format!("not a binary STL (size is not 84 + 50 x faces) nor a readable ASCII STL: {e}")
    })?;
    let vertices: Vec<[f32; 3]> = mesh.vertices.iter().map(|p| p.0).collect();
    if let Some(i) = vertices.iter().position(|p| p.iter().any(|x| !x.is_finite() || x.abs() > 2f32.powi(30))) {
        return Err(format!("vertex {i} is not finite or exceeds 2^30 in magnitude"));
    }
    Ok(RawMesh { vertices, faces: mesh.faces.iter().map(|f| f.vertices).collect() })
}

/// Whether the polygon `p` (at least 4 corners) is planar and convex, to a relative
/// tolerance of 1e-6: every fan triangle's normal points the same way and every corner lies
/// on the plane of the first three.
fn planar_convex(p: &[Vector3<f64>]) -> bool {
    let normal = (p[1] - p[0]).cross(&(p[2] - p[0]));
    let size = p.iter().map(|x| (x - p[0]).norm()).fold(0.0, f64::max);
    if normal.norm() == 0.0 || size == 0.0 {
        return false;
    }
    let unit = normal.normalize();
    let n = p.len();
    (0..n).all(|k| {
        let (a, b, c) = (p[k], p[(k + 1) % n], p[(k + 2) % n]);
        (b - a).cross(&(c - b)).dot(&unit) >= 0.0 && (p[k] - p[0]).dot(&unit).abs() <= 1e-6 * size
    })
}

/// Reads an OBJ (`tobj`): the faces of the first object, polygons split as a fan.
fn read_obj(bytes: &[u8]) -> Result<RawMesh, String> {
    let options = tobj::LoadOptions { triangulate: false, single_index: false, ignore_points: true, ignore_lines: true };
    let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &options, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| format!("not a readable OBJ file: {e}"))?;
    let Some(model) = models.first() else {
        return Err("the OBJ file has no faces".into());
    };
    let m = &model.mesh;
    let vertices: Vec<[f32; 3]> = m.positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    if let Some(i) = vertices.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
        return Err(format!("vertex {i} is not finite"));
    }
    let arities: Vec<usize> = if m.face_arities.is_empty() {
        vec![3; m.indices.len() / 3]
    } else {
        m.face_arities.iter().map(|&a| a as usize).collect()
    };
    let corner = |k: u32| -> Result<usize, String> {
        let k = k as usize;
        if k < vertices.len() { Ok(k) } else { Err(format!("a face names vertex {} of {}", k + 1, vertices.len())) }
    };
    let (mut faces, mut start) = (Vec::new(), 0);
    for (i, &n) in arities.iter().enumerate() {
        let idx: Vec<usize> = m.indices[start..start + n].iter().map(|&k| corner(k)).collect::<Result<_, _>>()?;
        start += n;
        if n < 3 {
            return Err(format!("face {} has {n} corners", i + 1));
        }
        if n > 3 {
            let p: Vec<Vector3<f64>> = idx.iter().map(|&k| vertices[k].map(f64::from).into()).collect();
            if !planar_convex(&p) {
                return Err(format!(
                    "face {} is a polygon of {n} corners that is not planar and convex: its split into \
                     triangles, hence the inertia, would depend on the reader (split it in the file)",
                    i + 1
                ));
            }
        }
        faces.extend((1..n - 1).map(|k| [idx[0], idx[k], idx[k + 1]]));
    }
    Ok(RawMesh { vertices, faces })
}

/// Where mesh files are found (`<compiler meshdir assetdir strippath>`, MJCF reference): the
/// main model file's folder, then `meshdir` (if relative), then the file name.
pub(super) struct MeshDirs {
    /// The folder of the main model file (`None` for a model given as text).
    pub model_dir: Option<PathBuf>,
    /// `meshdir`, else `assetdir`, else empty.
    pub meshdir: String,
    /// `strippath`: drop the folders of every file name.
    pub strippath: bool,
}

impl MeshDirs {
    fn resolve(&self, file: &str) -> Option<PathBuf> {
        let file = if self.strippath { file.rsplit(['/', '\\']).next().unwrap_or(file) } else { file };
        let path = Path::new(&self.meshdir).join(file);
        if path.is_absolute() {
            return Some(path);
        }
        self.model_dir.as_ref().map(|d| d.join(path))
    }
}

/// Every `<mesh>` of the model's `<asset>` sections, by name, with its mass per unit density.
pub(super) fn read_meshes<'a, 'input>(
    reader: &Reader<'a, 'input>,
    root: Node<'a, 'input>,
    dirs: &MeshDirs,
) -> Result<HashMap<String, MeshMass>, MjcfError> {
    let mut out = HashMap::new();
    for node in root.children().filter(|n| n.has_tag_name("asset")).flat_map(|a| a.children()).filter(|n| n.has_tag_name("mesh")) {
        let el = reader.element(node, &["mesh"], MAIN_CLASS)?;
        let (name, mass) = read_mesh(reader, &el, dirs)?;
        if out.insert(name.clone(), mass).is_some() {
            return Err(reader.src.error_node(node, MjcfErrorKind::Invalid(format!("two meshes are named \"{name}\""))));
        }
    }
    Ok(out)
}

/// One `<mesh>`: its name (the file's stem when it has none) and mass properties.
fn read_mesh<'a>(reader: &Reader<'a, '_>, el: &Element<'a, '_>, dirs: &MeshDirs) -> Result<(String, MeshMass), MjcfError> {
    let node = el.node;
    let unsupported = |what: String| reader.src.error_node(node, MjcfErrorKind::Unsupported(what));
    if reader.raw(el, "builtin").is_some() {
        return Err(unsupported("builtin meshes".into()));
    }
    if node.children().any(|c| c.has_tag_name("plugin")) || reader.raw(el, "plugin").is_some() {
        return Err(unsupported("meshes made by a plugin".into()));
    }
    let mode = match reader.keyword(el, "inertia", &["legacy", "exact", "shell", "convex"], 0)? {
        0 => MeshInertia::Legacy,
        1 => MeshInertia::Exact,
        2 => MeshInertia::Shell,
        _ => return Err(unsupported("inertia=\"convex\" (it needs the mesh's convex hull; use legacy, exact or shell)".into())),
    };
    let file = reader.own(el, "file");
    let name = match (reader.own(el, "name"), &file) {
        (Some(n), _) => n.value.to_string(),
        (None, Some(f)) => {
            let base = f.value.rsplit(['/', '\\']).next().unwrap_or(f.value);
            base.rsplit_once('.').map_or(base, |(stem, _)| stem).to_string()
        }
        (None, None) => return Err(reader.missing(el, "name")),
    };
    let inline_vertices = reader.own(el, "vertex");
    let inline_faces = reader.own(el, "face");
    let (raw, label) = match (&file, inline_vertices) {
        (Some(_), Some(v)) => {
            return Err(reader.error(&v, MjcfErrorKind::Invalid("a mesh takes its vertices from a file or from \"vertex\", not both".into())))
        }
        (Some(f), None) => {
            let path = dirs.resolve(f.value).ok_or_else(|| {
                reader.error(f, MjcfErrorKind::Unsupported("a mesh file in a model given as text (load it from its file)".into()))
            })?;
            let label = path.display().to_string();
            let mesh_error = |reason: String| reader.error(f, MjcfErrorKind::Mesh { file: label.clone(), reason });
            let content = reader.own(el, "content_type").map(|c| c.value.to_string());
            let ext = f.value.rsplit_once('.').map(|(_, e)| e.to_ascii_lowercase()).unwrap_or_default();
            let kind = match content.as_deref() {
                Some("model/stl") => "stl".to_string(),
                Some("model/obj") => "obj".to_string(),
                Some(other) => return Err(mesh_error(format!("content_type \"{other}\" (only model/stl and model/obj)"))),
                None => ext,
            };
            let bytes = std::fs::read(&path).map_err(|e| mesh_error(format!("cannot read it: {e}")))?;
            let raw = match kind.as_str() {
                "stl" => read_stl(&bytes),
                "obj" => read_obj(&bytes),
                "msh" => Err("MuJoCo's .msh format is not supported (convert it to STL or OBJ)".into()),
                other => Err(format!("unknown mesh format \".{other}\" (STL and OBJ are supported)")),
            }
            .map_err(&mesh_error)?;
            if inline_faces.is_some() {
                return Err(mesh_error("faces are given both in the file and in \"face\"".into()));
            }
            (raw, label)
        }
        (None, Some(v)) => {
            let numbers = reader.numbers(&v, 12, usize::MAX)?;
            if numbers.len() % 3 != 0 {
                return Err(reader.error(&v, MjcfErrorKind::BadNumber {
                    attribute: "vertex".into(),
                    value: v.value.into(),
                    expected: "a multiple of 3 numbers".into(),
                }));
            }
            let vertices: Vec<[f32; 3]> = numbers.chunks_exact(3).map(|p| [p[0] as f32, p[1] as f32, p[2] as f32]).collect();
            let Some(f) = inline_faces else {
                return Err(unsupported("a mesh with vertices but no faces (MuJoCo uses their convex hull)".into()));
            };
            let idx = reader.numbers(&f, 3, usize::MAX)?;
            if idx.len() % 3 != 0 || idx.iter().any(|&k| k < 0.0 || k.fract() != 0.0 || k as usize >= vertices.len()) {
                return Err(reader.error(&f, MjcfErrorKind::BadNumber {
                    attribute: "face".into(),
                    value: f.value.into(),
                    expected: format!("triples of vertex indices from 0 to {}", vertices.len() - 1),
                }));
            }
            let faces = idx.chunks_exact(3).map(|t| [t[0] as usize, t[1] as usize, t[2] as usize]).collect();
            (RawMesh { vertices, faces }, format!("mesh \"{name}\""))
        }
        (None, None) => return Err(reader.missing(el, "file")),
    };
    let at_mesh = |reason: String| match &file {
        Some(f) => reader.error(f, MjcfErrorKind::Mesh { file: label.clone(), reason }),
        None => reader.src.error_node(node, MjcfErrorKind::Mesh { file: label.clone(), reason }),
    };
    let source: Vec<Vector3<f64>> = raw.vertices.iter().map(|p| p.map(f64::from).into()).collect();
    let mut faces = raw.faces;
    if mode == MeshInertia::Exact {
        if let Some((a, b)) = inconsistent_edge(&source, &faces) {
            return Err(at_mesh(format!(
                "faces have inconsistent orientation (two faces use the edge from vertex {a} to vertex {b}); inertia=\"exact\" needs a consistently oriented mesh"
            )));
        }
    }
    let scale = reader.array::<3>(el, "scale")?.map_or(Vector3::repeat(1.0), Vector3::from);
    let refpos = reader.array::<3>(el, "refpos")?.map_or(Vector3::zeros(), Vector3::from);
    let refquat = match reader.array::<4>(el, "refquat")? {
        None => UnitQuaternion::identity(),
        Some(q) => {
            let q = Quaternion::new(q[0], q[1], q[2], q[3]);
            if q.norm() < MJ_MINVAL {
                let raw = reader.raw(el, "refquat").expect("refquat was read above");
                return Err(reader.error(&raw, MjcfErrorKind::BadOrientation {
                    attribute: "refquat".into(),
                    value: raw.value.into(),
                    reason: "a quaternion of zero length".into(),
                }));
            }
            UnitQuaternion::from_quaternion(q)
        }
    };
    if scale.x * scale.y * scale.z <= 0.0 {
        faces.iter_mut().for_each(|f| f.swap(1, 2));
    }
    let rot_t = refquat.to_rotation_matrix().into_inner().transpose();
    let vertices: Vec<Vector3<f64>> = source.iter().map(|p| (rot_t * (p - refpos)).component_mul(&scale)).collect();
    let mass = mesh_mass(&vertices, &faces, mode).map_err(at_mesh)?;
    Ok((name, mass))
}
