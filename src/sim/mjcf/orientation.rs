//! Frame orientations as MJCF writes them: `quat` (w x y z), `axisangle`, `euler` (with the
//! compiler's `eulerseq`), `xyaxes` and `zaxis`, following MuJoCo's compiler
//! (`user_util.cc`, `mjuu_frame`-style conversions).

use nalgebra::{Quaternion, Unit, UnitQuaternion, Vector3};

use super::attrs::{Element, Raw, Reader};
use super::error::{MjcfError, MjcfErrorKind};

/// The orientation attributes, at most one of which an element may carry.
const SPECIFIERS: [&str; 5] = ["quat", "axisangle", "euler", "xyaxes", "zaxis"];

/// Angle conventions from `<compiler>`.
#[derive(Clone, Copy, Debug)]
pub(super) struct AngleConvention {
    /// Radians per unit of the file's angles (π/180 for `angle="degree"`, MuJoCo's default).
    pub to_radians: f64,
    /// `eulerseq`: three of x y z (intrinsic, rotating axes) or X Y Z (extrinsic, fixed axes).
    pub eulerseq: [u8; 3],
}

impl Default for AngleConvention {
    fn default() -> Self {
        AngleConvention {
            to_radians: std::f64::consts::PI / 180.0,
            eulerseq: *b"xyz",
        }
    }
}

/// Whether a vector of this length can be normalised: at least MuJoCo's mjMINVAL (1e-15) and
/// finite (an overflowing length would normalise to zero or NaN).
pub(super) fn usable_length(length: f64) -> bool {
    (1e-15..f64::INFINITY).contains(&length)
}

/// The rotation taking the z axis to the direction of `v` by the smallest angle (MuJoCo's
/// `mjuu_z2quat`): about z × v by atan2(|z × v|, v_z); a half turn about x when v points along
/// −z. `v` must be non-zero.
pub(super) fn z_to(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    let cross = Vector3::z().cross(v);
    let s = cross.norm();
    if s < 1e-10 {
        if v.z < 0.0 {
            UnitQuaternion::from_quaternion(Quaternion::new(0.0, 1.0, 0.0, 0.0))
        } else {
            UnitQuaternion::identity()
        }
    } else {
        UnitQuaternion::from_axis_angle(&Unit::new_unchecked(cross / s), s.atan2(v.z))
    }
}

/// The orientation of `el` relative to its parent frame: identity when it has none. Errors: two
/// specifiers on one element, a zero quaternion or axis, a bad `eulerseq` letter, bad numbers.
pub(super) fn orientation<'a>(
    reader: &Reader<'a, '_>,
    el: &Element<'a, '_>,
    angles: &AngleConvention,
) -> Result<UnitQuaternion<f64>, MjcfError> {
    let own: Vec<Raw> = SPECIFIERS
        .iter()
        .filter_map(|s| reader.own(el, s))
        .collect();
    if own.len() > 1 {
        return Err(reader.error(
            &own[1],
            MjcfErrorKind::Invalid(format!(
                "more than one orientation ({} and {}) on one element",
                own[0].name, own[1].name
            )),
        ));
    }
    let raw = match own.first() {
        Some(r) => *r,
        None => match SPECIFIERS.iter().find_map(|s| reader.raw(el, s)) {
            Some(r) => r,
            None => return Ok(UnitQuaternion::identity()),
        },
    };
    let zero = |what: &str| {
        reader.error(
            &raw,
            MjcfErrorKind::BadOrientation {
                attribute: raw.name.into(),
                value: raw.value.into(),
                reason: format!("the {what} has zero (or overflowing) length"),
            },
        )
    };
    match raw.name {
        "quat" => {
            let q = reader.numbers(&raw, 4, 4)?;
            let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
            if !usable_length(quat.norm()) {
                return Err(zero("quaternion"));
            }
            Ok(UnitQuaternion::from_quaternion(quat))
        }
        "axisangle" => {
            let a = reader.numbers(&raw, 4, 4)?;
            let axis = Vector3::new(a[0], a[1], a[2]);
            if !usable_length(axis.norm()) {
                return Err(zero("rotation axis"));
            }
            Ok(UnitQuaternion::from_axis_angle(
                &Unit::new_normalize(axis),
                a[3] * angles.to_radians,
            ))
        }
        "euler" => {
            let e = reader.numbers(&raw, 3, 3)?;
            let mut q = UnitQuaternion::identity();
            for (angle, letter) in e.iter().zip(angles.eulerseq) {
                let axis = match letter.to_ascii_lowercase() {
                    b'x' => Vector3::x_axis(),
                    b'y' => Vector3::y_axis(),
                    _ => Vector3::z_axis(),
                };
                let r = UnitQuaternion::from_axis_angle(&axis, angle * angles.to_radians);
                // Lower case: about the rotated (moving) axes; upper case: about the fixed axes.
                q = if letter.is_ascii_lowercase() {
                    q * r
                } else {
                    r * q
                };
            }
            Ok(q)
        }
        "xyaxes" => {
            let v = reader.numbers(&raw, 6, 6)?;
            let x = Vector3::new(v[0], v[1], v[2]);
            if !usable_length(x.norm()) {
                return Err(zero("x axis"));
            }
            let x = x.normalize();
            let y = Vector3::new(v[3], v[4], v[5]);
            let y = y - x * x.dot(&y);
            if !usable_length(y.norm()) {
                return Err(zero("y axis orthogonal to x"));
            }
            let y = y.normalize();
            let z = x.cross(&y);
            let m = nalgebra::Matrix3::from_columns(&[x, y, z]);
            Ok(UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_matrix_unchecked(m),
            ))
        }
        _ => {
            let v = reader.numbers(&raw, 3, 3)?;
            let z = Vector3::new(v[0], v[1], v[2]);
            if !usable_length(z.norm()) {
                return Err(zero("z axis"));
            }
            Ok(z_to(&z.normalize()))
        }
    }
}
