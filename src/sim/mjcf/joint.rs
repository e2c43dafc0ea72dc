//! `<joint>` and `<freejoint>`: type, anchor, axis, limits and passive parameters.

use nalgebra::Vector3;

use super::attrs::{Element, Reader};
use super::error::{MjcfError, MjcfErrorKind};
use super::orientation::{usable_length, AngleConvention};
use crate::sim::model::JointType;

/// A joint as the file gives it, in its body's frame.
pub(super) struct JointSpec {
    pub name: String,
    pub kind: JointType,
    /// Anchor (`pos`) in the body frame (m); 0 for a free joint, whose `pos` MuJoCo ignores.
    pub anchor: Vector3<f64>,
    /// Unit axis in the body frame (hinge, slide).
    pub axis: Vector3<f64>,
    pub stiffness: f64,
    pub damping: f64,
    pub armature: f64,
    /// Limits in radians (hinge) or metres (slide), when limited.
    pub range: Option<(f64, f64)>,
    /// `ref` (rad or m; hinge and slide): the joint position at the pose the file gives, so
    /// MuJoCo's `qpos0`.
    pub reference: f64,
    /// `springref` (rad or m; hinge and slide): where the spring's force vanishes.
    pub springref: f64,
}

impl JointSpec {
    /// The weld of a joint-less body to a moving parent.
    pub fn fixed() -> Self {
        JointSpec {
            name: String::new(),
            kind: JointType::Fixed,
            anchor: Vector3::zeros(),
            axis: Vector3::z(),
            stiffness: 0.0,
            damping: 0.0,
            armature: 0.0,
            range: None,
            reference: 0.0,
            springref: 0.0,
        }
    }
}

/// Reads a `<joint>` (or, with `free_element`, a `<freejoint>`). `autolimits` is the compiler's
/// flag: with it, `limited="auto"` (the default) means "limited iff a range is given".
/// `ref` and `springref` have MuJoCo's meaning (hinge and slide): q = `ref` is the pose the file
/// gives (MuJoCo's `qpos0`), and the spring −k·(q − `springref`) pulls toward `springref`.
/// Errors: unknown type, zero axis, limited without range or with lower > upper, a limited
/// ball joint (unsupported), negative passive parameters, bad numbers.
pub(super) fn parse_joint<'a>(
    reader: &Reader<'a, '_>,
    el: &Element<'a, '_>,
    free_element: bool,
    angles: &AngleConvention,
    autolimits: bool,
) -> Result<JointSpec, MjcfError> {
    let name = reader
        .own(el, "name")
        .map_or(String::new(), |r| r.value.to_string());
    let kind = if free_element {
        JointType::Free
    } else {
        match reader.raw(el, "type") {
            None => JointType::Revolute,
            Some(raw) => match raw.value {
                "hinge" => JointType::Revolute,
                "slide" => JointType::Prismatic,
                "ball" => JointType::Ball,
                "free" => JointType::Free,
                other => {
                    return Err(
                        reader.error(&raw, MjcfErrorKind::UnknownJointType(other.to_string()))
                    )
                }
            },
        }
    };
    if free_element {
        // <freejoint> takes no defaults and has no passive parameters.
        return Ok(JointSpec {
            name,
            kind,
            ..JointSpec::fixed()
        });
    }
    reader.reject_nonzero(el, "frictionloss")?;
    reader.reject_nonzero(el, "springdamper")?;
    let anchor = match kind {
        JointType::Free => Vector3::zeros(),
        _ => reader
            .array::<3>(el, "pos")?
            .map_or(Vector3::zeros(), Vector3::from),
    };
    let axis = reader
        .array::<3>(el, "axis")?
        .map_or(Vector3::z(), Vector3::from);
    if !usable_length(axis.norm()) {
        let raw = reader
            .raw(el, "axis")
            .expect("a zero axis was read from the file");
        return Err(reader.error(
            &raw,
            MjcfErrorKind::BadOrientation {
                attribute: "axis".into(),
                value: raw.value.into(),
                reason: if axis.norm().is_finite() {
                    "the joint axis has zero length; give a nonzero direction, e.g. \"0 0 1\"".into()
                } else {
                    "the joint axis's length overflows a double; give the direction at a moderate scale, e.g. \"1 1 0\"".into()
                },
            },
        ));
    }
    let limited = match reader.keyword(el, "limited", &["false", "true", "auto"], 2)? {
        0 => false,
        1 => true,
        _ => autolimits && reader.raw(el, "range").is_some(),
    };
    let range = match (limited, kind) {
        (false, _) | (true, JointType::Free) => None,
        (true, JointType::Ball) => {
            return Err(reader.src.error_node(
                el.node,
                MjcfErrorKind::Unsupported("a limited ball joint".into()),
            ))
        }
        (true, _) => {
            let raw = reader.raw(el, "range").ok_or_else(|| {
                reader.src.error_node(
                    el.node,
                    MjcfErrorKind::Invalid("a limited joint needs a range".into()),
                )
            })?;
            let (lower, upper) = reader.interval(&raw, 2)?;
            let scale = if kind == JointType::Revolute {
                angles.to_radians
            } else {
                1.0
            };
            Some((lower * scale, upper * scale))
        }
    };
    // MuJoCo reads ref and springref for every type but uses them for hinges and slides only.
    let scale = if kind == JointType::Revolute {
        angles.to_radians
    } else {
        1.0
    };
    let scalar = matches!(kind, JointType::Revolute | JointType::Prismatic);
    let position = |name| -> Result<f64, MjcfError> {
        Ok(if scalar { reader.number(el, name, 0.0)? * scale } else { 0.0 })
    };
    let (reference, springref) = (position("ref")?, position("springref")?);
    Ok(JointSpec {
        name,
        kind,
        anchor,
        reference,
        springref,
        axis: axis.normalize(),
        stiffness: reader.nonnegative(el, "stiffness", 0.0)?,
        damping: reader.nonnegative(el, "damping", 0.0)?,
        armature: reader.nonnegative(el, "armature", 0.0)?,
        range,
    })
}
