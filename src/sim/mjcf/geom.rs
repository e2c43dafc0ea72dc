//! `<geom>`: shape, pose and mass, as MuJoCo's compiler reads them.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::attrs::{Element, Reader};
use super::error::{MjcfError, MjcfErrorKind};
use super::inertia::{MassPart, Solid};
use super::mesh::MeshMass;
use super::orientation::{orientation, usable_length, z_to, AngleConvention};
use crate::sim::model::{Shape, ShapeKind};

/// MuJoCo's default geom density (kg/m³), that of water.
const DEFAULT_DENSITY: f64 = 1000.0;

/// A parsed geom, in the frame of the body that holds it.
pub(super) struct Geom {
    /// The solid, or `None` for a mesh or a plane (allowed on static bodies only).
    pub solid: Option<Solid>,
    /// The mass properties per unit density of a mesh geom's mesh, in the mesh's frame.
    pub mesh: Option<MeshMass>,
    /// The geom frame in the body frame (capsule and cylinder axis along its z).
    pub pose: Isometry3<f64>,
    /// Mass (kg): the `mass` attribute, else density × volume.
    pub mass: f64,
    /// The `group` (0 by default); only groups in the compiler's `inertiagrouprange` add inertia.
    pub group: i64,
}

impl Geom {
    /// Whether it is a plane (no solid, no mesh).
    pub fn is_plane(&self) -> bool {
        self.solid.is_none() && self.mesh.is_none()
    }

    /// Its contribution to the body's mass properties, in the body frame. A mesh gives mass m
    /// at pose·c with principal moments m·(per-mass moments) along R(quat)·R(q), its frame as
    /// MuJoCo's compiler composes it ([`MeshMass::principal_frame`]).
    pub fn mass_part(&self) -> Option<MassPart> {
        if let Some(mesh) = &self.mesh {
            let (frame, per_mass) = mesh.principal_frame();
            let com = (self.pose * nalgebra::Point3::from(mesh.com)).coords;
            return Some(MassPart::from_principal(self.mass, com, &(self.pose.rotation * frame), &(per_mass * self.mass)));
        }
        let solid = self.solid?;
        Some(MassPart::from_principal(
            self.mass,
            self.pose.translation.vector,
            &self.pose.rotation,
            &solid.principal_inertia(self.mass),
        ))
    }

    /// The model's shape for it, in the body frame: spheres, capsules (our capsules run along
    /// local x, so the pose gains a rotation taking x to the geom's z) and boxes. Cylinders and
    /// ellipsoids add mass and inertia but have no shape in [`ShapeKind`], hence no contact
    /// points; so do meshes.
    pub fn shape(&self) -> Option<Shape> {
        let kind = match self.solid? {
            Solid::Sphere { radius } => ShapeKind::Sphere { radius },
            Solid::Capsule {
                radius,
                half_length,
            } => ShapeKind::Capsule {
                radius,
                half_length,
            },
            Solid::Box { half } => ShapeKind::Box { half_extents: half },
            Solid::Cylinder { .. } | Solid::Ellipsoid { .. } => return None,
        };
        let pose = match kind {
            ShapeKind::Capsule { .. } => {
                self.pose
                    * UnitQuaternion::from_axis_angle(
                        &Vector3::y_axis(),
                        -std::f64::consts::FRAC_PI_2,
                    )
            }
            _ => self.pose,
        };
        Some(Shape { kind, pose })
    }
}

/// Reads one `<geom>` element; `meshes` are the model's mesh assets by name. Errors: an
/// unsupported type, missing or non-positive sizes, a bad `fromto`, negative mass or density,
/// bad numbers or orientations, an unknown mesh, a primitive fitted to a mesh.
pub(super) fn parse_geom<'a>(
    reader: &Reader<'a, '_>,
    el: &Element<'a, '_>,
    angles: &AngleConvention,
    meshes: &HashMap<String, MeshMass>,
) -> Result<Geom, MjcfError> {
    const TYPES: [&str; 9] = [
        "sphere",
        "capsule",
        "cylinder",
        "box",
        "ellipsoid",
        "plane",
        "mesh",
        "hfield",
        "sdf",
    ];
    let kind = match reader.raw(el, "type") {
        None => 0,
        Some(raw) => TYPES
            .iter()
            .position(|t| *t == raw.value)
            .filter(|&i| i <= 6)
            .ok_or_else(|| {
                reader.error(&raw, MjcfErrorKind::UnknownGeomType(raw.value.to_string()))
            })?,
    };
    let mesh = match (kind, reader.raw(el, "mesh")) {
        (6, None) => return Err(reader.missing(el, "mesh")),
        (6, Some(raw)) => Some(*meshes.get(raw.value).ok_or_else(|| {
            reader.error(&raw, MjcfErrorKind::Invalid(format!("no mesh named \"{}\"", raw.value)))
        })?),
        (_, Some(raw)) => {
            return Err(reader.error(
                &raw,
                MjcfErrorKind::Unsupported(format!(
                    "a {} geom fitted to a mesh (only type=\"mesh\" geoms use meshes)",
                    TYPES[kind]
                )),
            ))
        }
        (_, None) => None,
    };
    let fromto = reader.array::<6>(el, "fromto")?;
    if fromto.is_some() && !matches!(kind, 1 | 2) {
        return Err(reader.src.error_node(
            el.node,
            MjcfErrorKind::Unsupported(format!(
                "fromto on a {} geom (only capsule and cylinder)",
                TYPES[kind]
            )),
        ));
    }
    // Sizes needed: sphere 1, capsule/cylinder 2 (1 with fromto), box/ellipsoid 3, plane and
    // mesh 0.
    let needed = match kind {
        0 => 1,
        1 | 2 if fromto.is_some() => 1,
        1 | 2 => 2,
        3 | 4 => 3,
        _ => 0,
    };
    let size = match reader.raw(el, "size") {
        Some(raw) => {
            let s = reader.numbers(&raw, needed.max(1), 3)?;
            if s.iter().take(needed).any(|&x| x <= 0.0) {
                return Err(reader.error(
                    &raw,
                    MjcfErrorKind::BadNumber {
                        attribute: "size".into(),
                        value: raw.value.into(),
                        expected: format!("the first {needed} sizes must be positive"),
                    },
                ));
            }
            s
        }
        None if needed == 0 => vec![],
        None => return Err(reader.missing(el, "size")),
    };

    let (pose, half_length) = match fromto {
        Some(f) => {
            let a = Vector3::new(f[0], f[1], f[2]);
            let b = Vector3::new(f[3], f[4], f[5]);
            // MuJoCo points the geom's z axis from the second point to the first.
            let d = a - b;
            if !usable_length(d.norm()) {
                let raw = reader.raw(el, "fromto").expect("fromto was read above");
                return Err(reader.error(
                    &raw,
                    MjcfErrorKind::BadNumber {
                        attribute: "fromto".into(),
                        value: raw.value.into(),
                        expected: "the two end points must differ".into(),
                    },
                ));
            }
            let pose =
                Isometry3::from_parts(Translation3::from((a + b) / 2.0), z_to(&d.normalize()));
            (pose, d.norm() / 2.0)
        }
        None => {
            let pos = reader
                .array::<3>(el, "pos")?
                .map_or(Vector3::zeros(), Vector3::from);
            let rot = orientation(reader, el, angles)?;
            (
                Isometry3::from_parts(Translation3::from(pos), rot),
                size.get(1).copied().unwrap_or(0.0),
            )
        }
    };
    let solid = match kind {
        0 => Some(Solid::Sphere { radius: size[0] }),
        1 => Some(Solid::Capsule {
            radius: size[0],
            half_length,
        }),
        2 => Some(Solid::Cylinder {
            radius: size[0],
            half_length,
        }),
        3 => Some(Solid::Box {
            half: Vector3::new(size[0], size[1], size[2]),
        }),
        4 => Some(Solid::Ellipsoid {
            radii: Vector3::new(size[0], size[1], size[2]),
        }),
        _ => None,
    };
    let measure = solid.map(|s| s.volume()).or(mesh.map(|m| m.measure));
    let mass = match (reader.raw(el, "mass"), measure) {
        (Some(_), _) => reader.nonnegative(el, "mass", 0.0)?,
        (None, Some(v)) => reader.nonnegative(el, "density", DEFAULT_DENSITY)? * v,
        (None, None) => 0.0,
    };
    if let Some(raw) = reader.raw(el, "shellinertia").filter(|r| r.value == "true") {
        return Err(reader.error(
            &raw,
            MjcfErrorKind::Unsupported("shellinertia=\"true\"".into()),
        ));
    }
    let group = reader.number(el, "group", 0.0)?;
    if group.fract() != 0.0 {
        let raw = reader.raw(el, "group").expect("group was read above");
        return Err(reader.error(
            &raw,
            MjcfErrorKind::BadNumber {
                attribute: "group".into(),
                value: raw.value.into(),
                expected: "an integer".into(),
            },
        ));
    }
    Ok(Geom {
        solid,
        mesh,
        pose,
        mass,
        group: group as i64,
    })
}
