//! Small statistics for the scene summaries: quantiles, the two-sample Kolmogorov-Smirnov test.

/// The `q`-quantile (`0 <= q <= 1`) of `x` by linear interpolation between order statistics (the
/// "type 7" definition of R and numpy's default): with `x` sorted, position `h = (n - 1) q`,
/// `x[floor h] + (h - floor h) (x[floor h + 1] - x[floor h])`. NaN for an empty sample.
pub fn quantile(x: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = x.to_vec();
    s.sort_by(f64::total_cmp);
    quantile_sorted(&s, q)
}

/// [`quantile`] of an already sorted sample.
pub fn quantile_sorted(s: &[f64], q: f64) -> f64 {
    if s.is_empty() || !(0.0..=1.0).contains(&q) {
        return f64::NAN;
    }
    let h = (s.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(s.len() - 1);
    s[lo] + (h - lo as f64) * (s[hi] - s[lo])
}

/// The median (the 0.5 [`quantile`]).
pub fn median(x: &[f64]) -> f64 {
    quantile(x, 0.5)
}

/// The two-sample Kolmogorov-Smirnov test of `a` against `b`.
///
/// `D = sup_x |F_a(x) - F_b(x)|` over the two empirical distribution functions (exact, ties included:
/// both functions are evaluated after every distinct value), and the asymptotic p-value
/// `Q_KS(lambda) = 2 sum_{k>=1} (-1)^(k-1) exp(-2 k^2 lambda^2)` with
/// `lambda = (sqrt(n_e) + 0.12 + 0.11 / sqrt(n_e)) D`, `n_e = n_a n_b / (n_a + n_b)` (Stephens' small-sample
/// correction, as in Numerical Recipes' `kstwo`). `(NaN, NaN)` when either sample is empty.
pub fn ks_two_sample(a: &[f64], b: &[f64]) -> (f64, f64) {
    if a.is_empty() || b.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / na - j as f64 / nb).abs());
    }
    let ne = na * nb / (na + nb);
    let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * d;
    (d, q_ks(lambda))
}

/// `Q_KS(lambda) = 2 sum_{k>=1} (-1)^(k-1) exp(-2 k^2 lambda^2)`, 1 for `lambda` near 0.
fn q_ks(lambda: f64) -> f64 {
    if lambda < 1e-3 {
        return 1.0;
    }
    let mut sum = 0.0;
    let mut sign = 1.0;
    for k in 1..=200 {
        let kf = k as f64;
        let term = sign * (-2.0 * kf * kf * lambda * lambda).exp();
        sum += term;
        if term.abs() < 1e-12 * sum.abs().max(1e-300) {
            return (2.0 * sum).clamp(0.0, 1.0);
        }
        sign = -sign;
    }
    (2.0 * sum).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let x = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(quantile(&x, 0.0), 1.0);
        assert_eq!(quantile(&x, 1.0), 4.0);
        assert_eq!(median(&x), 2.5);
        assert_eq!(quantile(&x, 0.25), 1.75);
        assert!(quantile(&[], 0.5).is_nan() && quantile(&x, 1.5).is_nan());
    }

    /// `D` by brute force: both empirical distribution functions at every sample value.
    fn d_brute(a: &[f64], b: &[f64]) -> f64 {
        let f = |s: &[f64], x: f64| s.iter().filter(|v| **v <= x).count() as f64 / s.len() as f64;
        a.iter()
            .chain(b)
            .map(|&x| (f(a, x) - f(b, x)).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn ks_statistic_matches_brute_force_with_ties() {
        let a = [1.0, 2.0, 2.0, 3.0, 5.0, 8.0, 8.0];
        let b = [2.0, 2.0, 4.0, 6.0, 7.0];
        assert_eq!(ks_two_sample(&a, &b).0, d_brute(&a, &b));
        // Pseudo-random samples with many ties (integers).
        let mut s = 12345u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) % 20) as f64
        };
        for n in [3, 10, 40] {
            let a: Vec<f64> = (0..n).map(|_| next()).collect();
            let b: Vec<f64> = (0..n + 7).map(|_| next() + 2.0).collect();
            assert_eq!(ks_two_sample(&a, &b).0, d_brute(&a, &b), "n = {n}");
        }
    }

    #[test]
    fn ks_extremes_and_p_values() {
        let a: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let (d, p) = ks_two_sample(&a, &a);
        assert_eq!((d, p), (0.0, 1.0));
        let b: Vec<f64> = (0..50).map(|i| 100.0 + i as f64).collect();
        let (d, p) = ks_two_sample(&a, &b);
        assert_eq!(d, 1.0);
        assert!(p < 1e-15, "disjoint samples of 50: p = {p}");
        // Q_KS(1.36) = 0.049 (the 5% critical value of the Kolmogorov distribution).
        assert!((q_ks(1.36) - 0.0494).abs() < 1e-3, "{}", q_ks(1.36));
        assert!((q_ks(0.5) - 0.9639).abs() < 1e-3, "{}", q_ks(0.5));
        assert!(ks_two_sample(&[], &a).0.is_nan());
    }
}
