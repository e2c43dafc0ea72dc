//! Mass properties exactly as MuJoCo's compiler computes them (`user_objects.cc`: geom volume
//! and principal inertia, then the body's mass, centre of mass and inertia about it).
//!
//! MuJoCo then diagonalises the body tensor into a principal frame (`body_iquat`,
//! `body_inertia`); [`BodyInertia`] keeps the full 3×3 tensor in the body's axes instead, which
//! is the same tensor: R·diag(body_inertia)·Rᵀ with R from `body_iquat`.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::sim::model::BodyInertia;

/// A solid primitive in its own frame (MuJoCo's geom frame: capsule and cylinder along z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Solid {
    /// Radius r.
    Sphere { radius: f64 },
    /// Radius r and half-length h of the cylindrical part, along z.
    Capsule { radius: f64, half_length: f64 },
    /// Radius r and half-length h, along z.
    Cylinder { radius: f64, half_length: f64 },
    /// Half extents (a, b, c).
    Box { half: Vector3<f64> },
    /// Semi-axes (a, b, c).
    Ellipsoid { radii: Vector3<f64> },
}

impl Solid {
    /// Volume V (m³): sphere 4/3·πr³; capsule πr²·2h + 4/3·πr³; cylinder πr²·2h; box 8abc;
    /// ellipsoid 4/3·πabc.
    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            Solid::Sphere { radius: r } => 4.0 / 3.0 * PI * r * r * r,
            Solid::Capsule {
                radius: r,
                half_length: h,
            } => PI * (r * r * 2.0 * h + 4.0 / 3.0 * r * r * r),
            Solid::Cylinder {
                radius: r,
                half_length: h,
            } => PI * r * r * 2.0 * h,
            Solid::Box { half } => 8.0 * half.x * half.y * half.z,
            Solid::Ellipsoid { radii } => 4.0 / 3.0 * PI * radii.x * radii.y * radii.z,
        }
    }

    /// Principal moments (kg·m²) about the centre, in the solid's frame, for mass m (uniform
    /// density). MuJoCo's formulas:
    /// - sphere: 2/5·m r²;
    /// - cylinder of height H = 2h: m(3r² + H²)/12 about x and y, m r²/2 about z;
    /// - capsule: the cylinder part (mass m_c) plus two hemispheres of total mass
    ///   m_s = m·4r/(4r + 3H), each axis x, y getting 2/5·m_s r² + m_s·H(3r + 2H)/8 and z 2/5·m_s r²;
    /// - box: m(b² + c²)/3 etc.; ellipsoid: m(b² + c²)/5 etc.
    pub fn principal_inertia(&self, m: f64) -> Vector3<f64> {
        match *self {
            Solid::Sphere { radius: r } => Vector3::repeat(2.0 * m * r * r / 5.0),
            Solid::Capsule {
                radius: r,
                half_length: h,
            } => {
                let height = 2.0 * h;
                let m_s = m * 4.0 * r / (4.0 * r + 3.0 * height);
                let m_c = m - m_s;
                let cyl_xy = m_c * (3.0 * r * r + height * height) / 12.0;
                let cyl_z = m_c * r * r / 2.0;
                let sphere = 2.0 * m_s * r * r / 5.0;
                let shift = m_s * height * (3.0 * r + 2.0 * height) / 8.0;
                Vector3::new(
                    cyl_xy + sphere + shift,
                    cyl_xy + sphere + shift,
                    cyl_z + sphere,
                )
            }
            Solid::Cylinder {
                radius: r,
                half_length: h,
            } => {
                let height = 2.0 * h;
                let xy = m * (3.0 * r * r + height * height) / 12.0;
                Vector3::new(xy, xy, m * r * r / 2.0)
            }
            Solid::Box { half: s } => Vector3::new(
                m * (s.y * s.y + s.z * s.z) / 3.0,
                m * (s.x * s.x + s.z * s.z) / 3.0,
                m * (s.x * s.x + s.y * s.y) / 3.0,
            ),
            Solid::Ellipsoid { radii: s } => Vector3::new(
                m * (s.y * s.y + s.z * s.z) / 5.0,
                m * (s.x * s.x + s.z * s.z) / 5.0,
                m * (s.x * s.x + s.y * s.y) / 5.0,
            ),
        }
    }
}

/// A point mass with rotational inertia: mass m, centre c, and the tensor about c in the
/// body's axes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MassPart {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl MassPart {
    /// A part whose principal moments `principal` lie along the axes of the frame `rotation`
    /// centred at `com`: I = R·diag(principal)·Rᵀ.
    pub fn from_principal(
        mass: f64,
        com: Vector3<f64>,
        rotation: &UnitQuaternion<f64>,
        principal: &Vector3<f64>,
    ) -> Self {
        let r = rotation.to_rotation_matrix().into_inner();
        MassPart {
            mass,
            com,
            inertia: r * Matrix3::from_diagonal(principal) * r.transpose(),
        }
    }
}

/// The body's mass properties from its parts (MuJoCo's `mjCBody` inertia from geoms):
/// M = Σ mᵢ, c = Σ mᵢ cᵢ / M, and I_c = Σ [Iᵢ + mᵢ(‖dᵢ‖² E − dᵢ dᵢᵀ)] with dᵢ = cᵢ − c
/// (parallel-axis theorem). No parts, or zero total mass, give a zero inertia at the origin.
pub(crate) fn combine(parts: &[MassPart]) -> BodyInertia {
    let mass: f64 = parts.iter().map(|p| p.mass).sum();
    if mass <= 0.0 {
        return BodyInertia {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        };
    }
    let com = parts
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.com * p.mass)
        / mass;
    let inertia = parts.iter().fold(Matrix3::zeros(), |acc, p| {
        let d = p.com - com;
        acc + p.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * p.mass
    });
    BodyInertia { mass, com, inertia }
}

/// MuJoCo's principal axes of a symmetric 3×3 tensor (`mjuu_eig3`, src/user/user_util.cc):
/// Jacobi rotations accumulated in a quaternion q, from the identity, each zeroing the largest
/// off-diagonal entry of D = R(q)ᵀ·I·R(q), until that entry is below 1e-12 or the rotation's
/// cosine exceeds 1 − 1e-12 (at most 500 rotations); then the eigenvalues are sorted in
/// decreasing order by quarter turns. Returns diag(D) and q, so that I ≈ R(q)·diag·R(q)ᵀ.
///
/// The early stop can leave the axes off by up to ≈1e-6 rad. A mesh's frame is these axes in
/// MuJoCo's compiler, and a geom's tensor is rebuilt from them, so a mesh geom's inertia is
/// formed through them here too (a rotated mesh otherwise differs by ≈1e-8 relative). MuJoCo
/// also passes a body of several geoms through this solver; the loader keeps that body's exact
/// sum, which agrees with MuJoCo's to 1e-9 on every fixture (docs/deviations.md).
pub(crate) fn mujoco_principal_axes(inertia: &Matrix3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    const EPS: f64 = 1e-12;
    let normalized = |q: nalgebra::Quaternion<f64>| UnitQuaternion::new_unchecked(q / q.norm());
    let mut q = UnitQuaternion::identity();
    let mut eig = Vector3::zeros();
    for _ in 0..500 {
        let r = q.to_rotation_matrix().into_inner();
        let d = r.transpose() * inertia * r;
        eig = d.diagonal();
        let (rk, ck, axis) = if d[(0, 1)].abs() > d[(0, 2)].abs() && d[(0, 1)].abs() > d[(1, 2)].abs() {
            (0, 1, 2)
        } else if d[(0, 2)].abs() > d[(1, 2)].abs() {
            (0, 2, 1)
        } else {
            (1, 2, 0)
        };
        if d[(rk, ck)].abs() < EPS {
            break;
        }
        let tau = (d[(ck, ck)] - d[(rk, rk)]) / (2.0 * d[(rk, ck)]);
        let t = if tau >= 0.0 { 1.0 / (tau + (1.0 + tau * tau).sqrt()) } else { -1.0 / (-tau + (1.0 + tau * tau).sqrt()) };
        let c = 1.0 / (1.0 + t * t).sqrt();
        if c > 1.0 - EPS {
            break;
        }
        let mut s = if tau >= 0.0 { -(0.5 - 0.5 * c).sqrt() } else { (0.5 - 0.5 * c).sqrt() };
        if axis == 1 {
            s = -s;
        }
        let mut v = [0.0; 3];
        v[axis] = s;
        let rotation = normalized(nalgebra::Quaternion::new((1.0 - s * s).sqrt(), v[0], v[1], v[2]));
        q = normalized(q.into_inner() * rotation.into_inner());
    }
    for j in 0..3 {
        let lead = j % 2;
        if eig[lead] + EPS < eig[lead + 1] {
            eig.swap_rows(lead, lead + 1);
            let h = std::f64::consts::FRAC_1_SQRT_2;
            let mut v = [0.0; 3];
            v[(lead + 2) % 3] = h;
            q = normalized(q.into_inner() * nalgebra::Quaternion::new(h, v[0], v[1], v[2]));
        }
    }
    (eig, q)
}
