//! Self-tests of the oracles on functions whose derivatives are known in closed form.
//!
//! - The dual oracle must be exact: |J·u (dual) − J·u (closed form)| ≤ 1e-12·(1 + |J·u|)
//!   entry-wise. Both are the same real number computed by a few dozen floating-point
//!   operations in different orders, so they differ by O(10·ε) ≈ 2e-15 relative; 1e-12 is the
//!   acceptance threshold of the foundations issue and leaves a margin of ~500.
//! - The finite-difference oracle must be within its own error estimate of the closed form.

use nalgebra::{Matrix3, RealField};
use proptest::prelude::*;
use shac_oracles::fd::{self, FdOptions};
use shac_oracles::strategies::{symmetric_vec, unit_quaternion, vec_in};
use shac_oracles::{dual, GenericFunction};

/// Entry-wise: dual exact to 1e-12, FD within its estimate.
fn assert_oracles<F: GenericFunction>(
    f: &F,
    x: &[f64],
    u: &[f64],
    exact: &[f64],
    opts: &FdOptions,
) -> Result<(), TestCaseError> {
    let (_, jd) = dual::jvp(f, x, u);
    let est = fd::directional_derivative(&|z: &[f64]| f.eval_f64(z), x, u, opts);
    for i in 0..exact.len() {
        prop_assert!(
            (jd[i] - exact[i]).abs() <= 1e-12 * (1.0 + exact[i].abs()),
            "dual output {}: {} vs exact {}",
            i,
            jd[i],
            exact[i]
        );
        prop_assert!(
            (est.value[i] - exact[i]).abs() <= est.error[i],
            "fd output {}: {} vs exact {}, error estimate {}",
            i,
            est.value[i],
            exact[i],
            est.error[i]
        );
    }
    Ok(())
}

/// p(x) = (x₀³ + 2x₀x₁² − x₂, x₀x₁x₂ + 5).
struct Polynomial;
impl GenericFunction for Polynomial {
    fn input_dim(&self) -> usize {
        3
    }
    fn output_dim(&self) -> usize {
        2
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let two: T = nalgebra::convert(2.0);
        let five: T = nalgebra::convert(5.0);
        vec![x[0] * x[0] * x[0] + two * x[0] * x[1] * x[1] - x[2], x[0] * x[1] * x[2] + five]
    }
}
fn polynomial_jvp(x: &[f64], u: &[f64]) -> Vec<f64> {
    vec![
        (3.0 * x[0] * x[0] + 2.0 * x[1] * x[1]) * u[0] + 4.0 * x[0] * x[1] * u[1] - u[2],
        x[1] * x[2] * u[0] + x[0] * x[2] * u[1] + x[0] * x[1] * u[2],
    ]
}

/// s(x) = (sin(exp(x₀))·log(1 + x₁²), exp(sin(x₀x₁))).
struct Transcendental;
impl GenericFunction for Transcendental {
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        2
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        vec![x[0].exp().sin() * (T::one() + x[1] * x[1]).ln(), (x[0] * x[1]).sin().exp()]
    }
}
fn transcendental_jvp(x: &[f64], u: &[f64]) -> Vec<f64> {
    let (e, l) = (x[0].exp(), (1.0 + x[1] * x[1]).ln());
    let g = (x[0] * x[1]).sin().exp() * (x[0] * x[1]).cos();
    vec![
        e.cos() * e * l * u[0] + e.sin() * 2.0 * x[1] / (1.0 + x[1] * x[1]) * u[1],
        g * (x[1] * u[0] + x[0] * u[1]),
    ]
}

/// inv(A) for A ∈ ℝ³ˣ³ (column-major flattening); d(A⁻¹) = −A⁻¹·dA·A⁻¹.
struct Inverse3;
impl GenericFunction for Inverse3 {
    fn input_dim(&self) -> usize {
        9
    }
    fn output_dim(&self) -> usize {
        9
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let a = Matrix3::from_column_slice(x);
        a.try_inverse().expect("test inputs are well conditioned").as_slice().to_vec()
    }
}
fn inverse3_jvp(x: &[f64], u: &[f64]) -> Vec<f64> {
    let ai = Matrix3::from_column_slice(x).try_inverse().unwrap();
    (-ai * Matrix3::from_column_slice(u) * ai).as_slice().to_vec()
}

/// Rotation of v by the unit quaternion q = (w, r): v' = v + 2w(r×v) + 2r×(r×v).
/// Inputs (w, rx, ry, rz, vx, vy, vz).
struct QuaternionRotation;
impl GenericFunction for QuaternionRotation {
    fn input_dim(&self) -> usize {
        7
    }
    fn output_dim(&self) -> usize {
        3
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let two: T = nalgebra::convert(2.0);
        let w = x[0];
        let r = nalgebra::Vector3::new(x[1], x[2], x[3]);
        let v = nalgebra::Vector3::new(x[4], x[5], x[6]);
        let rv = r.cross(&v);
        let out = v + rv * (two * w) + r.cross(&rv) * two;
        vec![out[0], out[1], out[2]]
    }
}
fn quaternion_rotation_jvp(x: &[f64], u: &[f64]) -> Vec<f64> {
    use nalgebra::Vector3;
    let (w, dw) = (x[0], u[0]);
    let (r, dr) = (Vector3::new(x[1], x[2], x[3]), Vector3::new(u[1], u[2], u[3]));
    let (v, dv) = (Vector3::new(x[4], x[5], x[6]), Vector3::new(u[4], u[5], u[6]));
    let rv = r.cross(&v);
    let drv = dr.cross(&v) + r.cross(&dv);
    let d = dv + rv * (2.0 * dw) + drv * (2.0 * w) + (dr.cross(&rv) + r.cross(&drv)) * 2.0;
    vec![d[0], d[1], d[2]]
}

/// n(x) = x/‖x‖ in ℝ⁴; J·u = (u − n(n·u))/‖x‖.
struct Normalise;
impl GenericFunction for Normalise {
    fn input_dim(&self) -> usize {
        4
    }
    fn output_dim(&self) -> usize {
        4
    }
    fn eval<T: RealField + Copy>(&self, x: &[T]) -> Vec<T> {
        let n = x.iter().fold(T::zero(), |s, v| s + *v * *v).sqrt();
        x.iter().map(|v| *v / n).collect()
    }
}
fn normalise_jvp(x: &[f64], u: &[f64]) -> Vec<f64> {
    let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    let nu: f64 = x.iter().zip(u).map(|(a, b)| a * b).sum::<f64>() / norm;
    x.iter().zip(u).map(|(xi, ui)| (ui - xi / norm * nu) / norm).collect()
}

/// A diagonally dominant 3×3 matrix: identity·4 plus entries in [−1, 1], so ‖A⁻¹‖ ≤ 1.
fn well_conditioned_3x3() -> impl Strategy<Value = Vec<f64>> {
    symmetric_vec(9, 1.0).prop_map(|mut v| {
        for i in 0..3 {
            v[i * 4] += 4.0;
        }
        v
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn polynomial(x in symmetric_vec(3, 3.0), u in symmetric_vec(3, 1.0)) {
        assert_oracles(&Polynomial, &x, &u, &polynomial_jvp(&x, &u), &FdOptions::default())?;
        assert_oracles(&Polynomial, &x, &u, &polynomial_jvp(&x, &u),
            &FdOptions { richardson: true, ..FdOptions::default() })?;
    }

    #[test]
    fn sin_exp_log(x in symmetric_vec(2, 1.5), u in symmetric_vec(2, 1.0)) {
        assert_oracles(&Transcendental, &x, &u, &transcendental_jvp(&x, &u), &FdOptions::default())?;
        assert_oracles(&Transcendental, &x, &u, &transcendental_jvp(&x, &u),
            &FdOptions { richardson: true, ..FdOptions::default() })?;
    }

    #[test]
    fn matrix_inverse(a in well_conditioned_3x3(), u in symmetric_vec(9, 1.0)) {
        assert_oracles(&Inverse3, &a, &u, &inverse3_jvp(&a, &u), &FdOptions::default())?;
    }

    #[test]
    fn quaternion_rotation(q in unit_quaternion(), v in symmetric_vec(3, 2.0), u in symmetric_vec(7, 1.0)) {
        let x: Vec<f64> = q.iter().chain(&v).copied().collect();
        assert_oracles(&QuaternionRotation, &x, &u, &quaternion_rotation_jvp(&x, &u), &FdOptions::default())?;
    }

    #[test]
    fn vector_normalisation(x in vec_in(4, 0.5, 2.0), u in symmetric_vec(4, 1.0)) {
        assert_oracles(&Normalise, &x, &u, &normalise_jvp(&x, &u), &FdOptions::default())?;
    }
}

/// The full-Jacobian oracles agree with the closed form of the matrix inverse.
#[test]
fn jacobian_of_inverse_matches_closed_form() {
    let a = [4.0, 0.5, -0.25, 0.75, 5.0, 0.125, -0.5, 0.25, 3.5];
    let jd = dual::jacobian(&Inverse3, &a);
    let (jf, je) = fd::jacobian(&|z: &[f64]| Inverse3.eval_f64(z), &a, &FdOptions::default());
    let mut e = [0.0; 9];
    for j in 0..9 {
        e[j] = 1.0;
        let col = inverse3_jvp(&a, &e);
        e[j] = 0.0;
        for i in 0..9 {
            assert!((jd[(i, j)] - col[i]).abs() <= 1e-12 * (1.0 + col[i].abs()));
            assert!((jf[(i, j)] - col[i]).abs() <= je[(i, j)], "fd entry ({i},{j})");
        }
    }
}
