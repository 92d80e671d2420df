//! Combining independent one-sided tests: Stouffer's Z.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};

use super::{StatsError, finite};

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stouffer {
    /// Σ Φ⁻¹(1 − pᵢ) / √k.
    pub z: f64,
    /// One-sided: 1 − Φ(Z).
    pub p: f64,
    pub k: usize,
}

/// Stouffer's combination of one-sided p-values, as `scipy.stats.combine_pvalues(p,
/// method="stouffer")` computes it. Each zᵢ is taken as −Φ⁻¹(pᵢ), which equals Φ⁻¹(1 − pᵢ)
/// without the cancellation of forming 1 − pᵢ for small pᵢ; likewise p = Φ(−Z) via the
/// survival function. A p-value of exactly 0 or 1 has an infinite z and is refused.
pub fn stouffer(p: &[f64]) -> Result<Stouffer, StatsError> {
    finite("p", p)?;
    if let Some(index) = p.iter().position(|&x| !(x > 0.0 && x < 1.0)) {
        return Err(StatsError::NotInOpenUnit {
            what: "p",
            index,
            value: p[index],
        });
    }
    let normal = Normal::standard();
    let sum: f64 = p.iter().map(|&pi| -normal.inverse_cdf(pi)).sum();
    let z = sum / (p.len() as f64).sqrt();
    Ok(Stouffer {
        z,
        p: normal.sf(z),
        k: p.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// scipy.stats.combine_pvalues([0.01, 0.2, 0.3, 0.04], method="stouffer") and
    /// ([0.5, 0.5]) (tests/reference/stats_reference.py, `stouffer`).
    #[test]
    fn stouffer_matches_scipy() {
        let s = stouffer(&[0.01, 0.2, 0.3, 0.04]).unwrap();
        assert!((s.z - REF_Z).abs() < 1e-12, "z = {}", s.z);
        // statrs' normal quantile agrees with scipy's to about 1e-12 relative.
        assert!((s.p - REF_P).abs() < 1e-10 * REF_P, "p = {}", s.p);
        let half = stouffer(&[0.5, 0.5]).unwrap();
        assert!(half.z.abs() < 1e-15 && (half.p - 0.5).abs() < 1e-15);
    }
    const REF_Z: f64 = 2.7215278457869827;
    const REF_P: f64 = 0.0032490455152471517;

    #[test]
    fn stouffer_refuses_p_values_outside_the_open_unit_interval() {
        assert!(stouffer(&[0.2, 0.0]).is_err());
        assert!(stouffer(&[1.0]).is_err());
        assert!(stouffer(&[]).is_err());
        assert!(stouffer(&[f64::NAN]).is_err());
    }
}
