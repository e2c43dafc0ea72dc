//! The statistics of a comparison across seeds: mean, sample standard deviation, the Student-t
//! 95 % confidence interval of the mean, Welch's t-test on the means and the Brown–Forsythe test
//! on the variances. Distribution functions from `statrs`.

use statrs::distribution::{ContinuousCDF, FisherSnedecor, StudentsT};

/// Mean and sample standard deviation (n − 1 in the denominator; 0 for one value).
pub fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = if x.len() > 1 { x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
    (mean, var.sqrt())
}

/// The half-width t₀.₉₇₅,ₙ₋₁ · s/√n of the 95 % confidence interval of the mean (Student t,
/// assuming normal seeds); `None` for fewer than two values.
pub fn ci95_half_width(x: &[f64]) -> Option<f64> {
    if x.len() < 2 {
        return None;
    }
    let n = x.len() as f64;
    let t = StudentsT::new(0.0, 1.0, n - 1.0).ok()?.inverse_cdf(0.975);
    Some(t * mean_std(x).1 / n.sqrt())
}

/// Welch's two-sided t-test of equal means without assuming equal variances:
///
///   t = (x̄ − ȳ)/√(sₓ²/nₓ + s_y²/n_y),
///   ν = (sₓ²/nₓ + s_y²/n_y)² / ((sₓ²/nₓ)²/(nₓ−1) + (s_y²/n_y)²/(n_y−1)),
///
/// p = 2·P(T_ν > |t|) (Welch 1947). `None` for fewer than two values in a group or zero
/// variance in both.
pub fn welch_p(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() < 2 || y.len() < 2 {
        return None;
    }
    let ((mx, sx), (my, sy)) = (mean_std(x), mean_std(y));
    let (vx, vy) = (sx * sx / x.len() as f64, sy * sy / y.len() as f64);
    if vx + vy == 0.0 {
        return None;
    }
    let t = (mx - my) / (vx + vy).sqrt();
    let df = (vx + vy).powi(2) / (vx * vx / (x.len() as f64 - 1.0) + vy * vy / (y.len() as f64 - 1.0));
    let dist = StudentsT::new(0.0, 1.0, df).ok()?;
    Some(2.0 * (1.0 - dist.cdf(t.abs())))
}

/// The median (mean of the two middle values for an even count).
fn median(x: &[f64]) -> f64 {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 { s[n / 2] } else { (s[n / 2 - 1] + s[n / 2]) / 2.0 }
}

/// The Brown–Forsythe test of equal variances (Brown & Forsythe 1974; Levene's test about the
/// median): the one-way ANOVA F statistic on zᵢⱼ = |xᵢⱼ − median(xᵢ)| over the k = 2 groups,
///
///   F = (N − k)/(k − 1) · Σᵢ nᵢ (z̄ᵢ − z̄)² / Σᵢⱼ (zᵢⱼ − z̄ᵢ)²,
///
/// p = P(F_{k−1, N−k} > F). `None` for fewer than two values in a group or no spread at all.
pub fn brown_forsythe_p(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() < 2 || y.len() < 2 {
        return None;
    }
    let z: Vec<Vec<f64>> = [x, y].iter().map(|g| { let m = median(g); g.iter().map(|v| (v - m).abs()).collect() }).collect();
    let total = (x.len() + y.len()) as f64;
    let grand = z.iter().flatten().sum::<f64>() / total;
    let means: Vec<f64> = z.iter().map(|g| g.iter().sum::<f64>() / g.len() as f64).collect();
    let between: f64 = z.iter().zip(&means).map(|(g, m)| g.len() as f64 * (m - grand).powi(2)).sum();
    let within: f64 = z.iter().zip(&means).map(|(g, m)| g.iter().map(|v| (v - m).powi(2)).sum::<f64>()).sum();
    // With two values per group zᵢ₁ = zᵢ₂ exactly, and `within` is rounding: no spread to test.
    let scale: f64 = z.iter().flatten().map(|v| v * v).sum();
    if within <= 1e-12 * scale {
        return None;
    }
    let f = (total - 2.0) * between / within;
    let dist = FisherSnedecor::new(1.0, total - 2.0).ok()?;
    Some(1.0 - dist.cdf(f))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The README's Ant runs (SHAC and shac-td, 5 seeds each) and Hopper runs (3 each); the
    /// expected values were computed once with SciPy 1.10.1 (`ttest_ind(equal_var=False)`,
    /// `levene(center='median')`, `t.ppf(0.975, n-1)·s/√n`) and are pinned here.
    const ANT_SHAC: [f64; 5] = [5936.0, 5315.0, 5824.0, 6028.0, 5889.0];
    const ANT_TD: [f64; 5] = [5567.0, 5435.0, 5627.0, 5163.0, 5545.0];
    const HOP_SHAC: [f64; 3] = [2171.0, 3389.0, 4541.0];
    const HOP_TD: [f64; 3] = [4169.0, 62.0, 3523.0];

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn agrees_with_scipy() {
        let (m, s) = mean_std(&ANT_SHAC);
        assert!(close(m, 5798.4, 1e-14) && close(s, 280.2629122805941, 1e-13), "{m} {s}");
        assert!(close(ci95_half_width(&ANT_SHAC).unwrap(), 347.99236821055393, 1e-9));
        assert!(close(ci95_half_width(&ANT_TD).unwrap(), 228.21230327879812, 1e-9));
        // statrs's incomplete beta is accurate to ~1e-10 relative here; 1e-8 leaves room.
        let cases = [
            (&ANT_SHAC[..], &ANT_TD[..], 0.06348012516019802, 0.7239011895693632),
            (&HOP_SHAC[..], &HOP_TD[..], 0.6255906908379625, 0.6364449787299329),
            (&ANT_SHAC[..], &HOP_SHAC[..], 0.06640239553260759, 0.09926039483302278),
        ];
        for (x, y, welch, bf) in cases {
            let (pw, pb) = (welch_p(x, y).unwrap(), brown_forsythe_p(x, y).unwrap());
            assert!(close(pw, welch, 1e-8), "Welch {pw} vs SciPy {welch}");
            assert!(close(pb, bf, 1e-8), "Brown–Forsythe {pb} vs SciPy {bf}");
        }
    }

    #[test]
    fn degenerate_groups_give_none() {
        assert_eq!(welch_p(&[1.0], &[1.0, 2.0]), None);
        assert_eq!(welch_p(&[1.0, 1.0], &[2.0, 2.0]), None);
        assert_eq!(brown_forsythe_p(&[1.0, 1.0], &[2.0, 2.0]), None);
        // Two seeds per group: |x − median| is half the range for both, no within-group spread.
        assert_eq!(brown_forsythe_p(&[-2694.3, -2482.1], &[-2675.7, -2483.2]), None);
        assert_eq!(ci95_half_width(&[3.0]), None);
        assert_eq!(mean_std(&[3.0]), (3.0, 0.0));
    }
}
