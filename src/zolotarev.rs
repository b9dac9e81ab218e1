//! Zolotarev's best rational approximation of sign(x) on [-1, -ℓ] ∪ [ℓ, 1].
//!
//! The high-band projector of a patch is P_h = (I + sign(A)) / 2 for A = (L - σI) / s with σ
//! in the spectral gap at the cut (section 4 only ever needs P_h V, never the eigenvectors).
//! Zolotarev's function of type (2r+1, 2r) is the optimal rational approximation of sign
//! (N. I. Achieser, "Theory of approximation", §50; Nakatsukasa & Freund, SIAM Review 58,
//! 2016): its error falls like exp(-π² r / ln(4/ℓ)), so about 20 poles reach 1e-10 even for
//! a relative gap of 1e-4. It is used in the partial-fraction form
//!
//!   sign(x) ≈ x (m0 + Σ_j w_j / (x² + c_j)),
//!
//! which needs one symmetric positive definite solve with A² + c_j I per pole.

/// Coefficients of the approximation: `sign(x) ≈ x (m0 + Σ_j w_j / (x² + c_j))`.
#[derive(Debug, Clone)]
pub(crate) struct Zolotarev {
    pub m0: f64,
    pub weights: Vec<f64>,
    pub shifts: Vec<f64>,
    /// max |sign(x) - approximation| over [-1, -ℓ] ∪ [ℓ, 1] (measured on a fine grid).
    pub error: f64,
}

/// The arithmetic-geometric mean sequence for the modulus k with complementary modulus
/// `kp` = sqrt(1 - k²) (Abramowitz & Stegun 16.4, 17.6): (a_n, c_n). Starting from k' keeps
/// full precision when k is within rounding of 1, as it is for small ℓ.
fn agm(kp: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut a, mut b, mut c) = (1.0f64, kp, ((1.0 - kp) * (1.0 + kp)).sqrt());
    let (mut av, mut cv) = (vec![a], vec![c]);
    for _ in 0..64 {
        if c.abs() <= 1e-17 * a {
            break;
        }
        let (na, nb) = ((a + b) / 2.0, (a * b).sqrt());
        c = (a - b) / 2.0;
        a = na;
        b = nb;
        av.push(a);
        cv.push(c);
    }
    (av, cv)
}

/// Complete elliptic integral K for the AGM sequence (A&S 17.6.1).
fn complete_k(a: &[f64]) -> f64 {
    std::f64::consts::PI / (2.0 * a[a.len() - 1])
}

/// Jacobi sn(u) and cn(u) by the descending AGM recursion for the amplitude (A&S 16.4.3).
fn sn_cn(u: f64, a: &[f64], c: &[f64]) -> (f64, f64) {
    let n = a.len() - 1;
    let mut phi = 2f64.powi(n as i32) * a[n] * u;
    for i in (1..=n).rev() {
        phi = (phi + (c[i] / a[i] * phi.sin()).asin()) / 2.0;
    }
    (phi.sin(), phi.cos())
}

impl Zolotarev {
    /// The approximation with `r` poles for the gap ℓ (0 < ℓ < 1).
    pub(crate) fn new(ell: f64, r: usize) -> Self {
        assert!(ell > 0.0 && ell < 1.0 && r >= 1);
        // The Zolotarev points c_i = ℓ² sn²(iK'/(2r+1); ℓ') / cn²(iK'/(2r+1); ℓ'), i = 1..2r,
        // with the complementary modulus ℓ' = sqrt(1 - ℓ²) and K' = K(ℓ').
        let (a, c) = agm(ell);
        let kk = complete_k(&a);
        let pts: Vec<f64> = (1..=2 * r)
            .map(|i| {
                let (sn, cn) = sn_cn(i as f64 * kk / (2 * r + 1) as f64, &a, &c);
                ell * ell * (sn * sn) / (cn * cn)
            })
            .collect();
        let odd: Vec<f64> = (0..r).map(|j| pts[2 * j]).collect(); // c_1, c_3, ...: poles
        let even: Vec<f64> = (0..r).map(|j| pts[2 * j + 1]).collect(); // c_2, c_4, ...: zeros
        // Partial fractions of Π_j (y + c_{2j}) / (y + c_{2j-1}) = 1 + Σ_j a_j / (y + c_{2j-1}).
        let residues: Vec<f64> = (0..r)
            .map(|j| {
                let num: f64 = even.iter().map(|&e| e - odd[j]).product();
                let den: f64 = (0..r)
                    .filter(|&k| k != j)
                    .map(|k| odd[k] - odd[j])
                    .product();
                num / den
            })
            .collect();
        let unscaled = |x: f64| {
            let y = x * x;
            x * (1.0
                + residues
                    .iter()
                    .zip(&odd)
                    .map(|(w, c)| w / (y + c))
                    .sum::<f64>())
        };
        // The optimal scale centres the equioscillating range of the unscaled function on 1.
        let grid = 4000;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..=grid {
            let x = ell.powf(1.0 - i as f64 / grid as f64);
            let z = unscaled(x);
            lo = lo.min(z);
            hi = hi.max(z);
        }
        let m = 2.0 / (lo + hi);
        Zolotarev {
            m0: m,
            weights: residues.iter().map(|w| m * w).collect(),
            shifts: odd,
            error: (hi - lo) / (hi + lo),
        }
    }

    /// [`Zolotarev::for_tolerance`] for the gap ℓ rounded down to the grid 2^(-j/16), from a
    /// process-wide cache: a smaller ℓ is valid for every wider gap, and forming the
    /// coefficients (thousands of elliptic-function and power evaluations) measured about
    /// half the cost of a 500-vertex patch. The result depends on ℓ, `tol` and `max_poles`
    /// alone, so the cache never changes an output.
    pub(crate) fn cached_for_tolerance(
        ell: f64,
        tol: f64,
        max_poles: usize,
    ) -> Option<std::sync::Arc<Self>> {
        use std::collections::HashMap;
        use std::sync::{Arc, Mutex, OnceLock};
        type Key = (i64, u64, usize);
        static CACHE: OnceLock<Mutex<HashMap<Key, Option<Arc<Zolotarev>>>>> = OnceLock::new();
        if !(ell > 0.0 && ell < 1.0) {
            return None;
        }
        let j = (-16.0 * ell.log2()).ceil() as i64;
        let key = (j, tol.to_bits(), max_poles);
        let cache = CACHE.get_or_init(Default::default);
        if let Some(z) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return z.clone();
        }
        let ell_q = (-(j as f64) / 16.0).exp2();
        let z = Self::for_tolerance(ell_q, tol, max_poles).map(Arc::new);
        cache
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key, z.clone());
        z
    }

    /// The fewest poles (at most `max_poles`) whose error is at most `tol`.
    pub(crate) fn for_tolerance(ell: f64, tol: f64, max_poles: usize) -> Option<Self> {
        // Start near the asymptotic count r ≈ ln(4/ℓ) ln(4/tol) / π².
        let guess = ((4.0 / ell).ln() * (4.0 / tol).ln() / std::f64::consts::PI.powi(2)) as usize;
        let mut r = guess.saturating_sub(3).max(1);
        while r <= max_poles {
            let z = Self::new(ell, r);
            if z.error <= tol {
                return Some(z);
            }
            r += 1;
        }
        None
    }

    /// The approximation at a scalar x.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn eval(&self, x: f64) -> f64 {
        let y = x * x;
        x * (self.m0
            + self
                .weights
                .iter()
                .zip(&self.shifts)
                .map(|(w, c)| w / (y + c))
                .sum::<f64>())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elliptic_functions_match_known_values() {
        // k = 1/sqrt(2): K = 1.854074677301372 (A&S table 17.1).
        let kp = 1.0 / 2f64.sqrt();
        let (a, c) = agm(kp);
        assert!((complete_k(&a) - 1.854_074_677_301_372).abs() < 1e-13);
        // sn² + cn² = 1, sn(K) = 1, and sn(u) ≈ sin(u) as k → 0 (k' → 1).
        let (sn, cn) = sn_cn(complete_k(&a), &a, &c);
        assert!((sn - 1.0).abs() < 1e-12 && cn.abs() < 1e-6);
        let (sn, cn) = sn_cn(0.3, &a, &c);
        assert!((sn * sn + cn * cn - 1.0).abs() < 1e-14);
        let (a0, c0) = agm(1.0 - 1e-12);
        let (sn, _) = sn_cn(0.7, &a0, &c0);
        assert!((sn - 0.7f64.sin()).abs() < 1e-9);
    }

    #[test]
    fn approximates_sign_within_its_error_and_converges_geometrically() {
        for &ell in &[1e-1, 1e-3, 1e-5] {
            let mut last = 1.0;
            for r in [4, 8, 12, 16] {
                let z = Zolotarev::new(ell, r);
                assert!(z.error < last, "ℓ={ell} r={r}: {} !< {last}", z.error);
                last = z.error;
                // Checked on points the error grid did not use, both signs.
                for i in 0..=997 {
                    let x = ell.powf(1.0 - i as f64 / 997.0);
                    for s in [1.0, -1.0] {
                        let e = (z.eval(s * x) - s).abs();
                        assert!(e <= z.error * 1.01 + 1e-15, "ℓ={ell} r={r} x={x}: {e}");
                    }
                }
            }
        }
        // The classic rate: error ≈ 4 exp(-π² r / ln(4/ℓ)) within a small factor.
        let (ell, r) = (1e-4, 20);
        let z = Zolotarev::new(ell, r);
        let rate = 4.0 * (-std::f64::consts::PI.powi(2) * r as f64 / (4.0 / ell).ln()).exp();
        assert!(
            z.error < 4.0 * rate && z.error > rate / 16.0,
            "{} vs {rate}",
            z.error
        );
        let t = Zolotarev::for_tolerance(1e-4, 1e-10, 60).unwrap();
        assert!(t.error <= 1e-10);
        assert!(Zolotarev::new(1e-4, t.weights.len() - 1).error > 1e-10);
    }
}
