//! Magnitudes and tolerances of the interface values, one per connection: the convergence test of
//! the coupling iterations and the normalisation of the error estimate.
//!
//! A connection's *scale* is the largest of its nominal magnitude (given by whoever builds the
//! system; 0 = none) and the largest |value| accepted so far. A residual or error e of the
//! connection is within tolerance when |e| ≤ atol + rtol · max(|value|, scale).

use vbi_core::{Error, Result};

#[derive(Clone, Debug)]
pub(super) struct Scales {
    atol: Vec<f64>,
    nominal: Vec<f64>,
    /// Per connection: the largest |value| and the largest local error estimate accepted.
    seen: Vec<Seen>,
}

#[derive(Clone, Copy, Debug, Default)]
struct Seen {
    peak: f64,
    defect: f64,
}

/// `v` (one per connection, or empty = all 0) checked finite and ≥ 0.
fn per_connection(v: &[f64], n: usize, field: &str) -> Result<Vec<f64>> {
    if v.is_empty() {
        return Ok(vec![0.0; n]);
    }
    if v.len() != n {
        return Err(Error::param(
            field,
            format!("needs one value per connection ({n}), got {}", v.len()),
        ));
    }
    if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
        return Err(Error::param(
            field,
            format!("must be finite and >= 0, got {x}"),
        ));
    }
    Ok(v.to_vec())
}

impl Scales {
    pub fn new(n: usize, atol: &[f64], nominal: &[f64]) -> Result<Self> {
        Ok(Scales {
            atol: per_connection(atol, n, "atol")?,
            nominal: per_connection(nominal, n, "nominal")?,
            seen: vec![Seen::default(); n],
        })
    }

    /// The scale of connection `ci` (0 while nothing is known of it).
    #[inline]
    pub fn scale(&self, ci: usize) -> f64 {
        self.seen[ci].peak.max(self.nominal[ci])
    }

    /// The tolerance of connection `ci` at `value` for the relative tolerance `rtol`.
    #[inline]
    pub fn threshold(&self, ci: usize, rtol: f64, value: f64) -> f64 {
        self.atol[ci] + rtol * value.abs().max(self.scale(ci))
    }

    /// A positive weight for the scaled space of the iterations: the scale, or the tolerance
    /// floor (atol / rtol), or 1 when the connection is still zero and has neither.
    #[inline]
    pub fn weight(&self, ci: usize, rtol: f64, value: f64) -> f64 {
        let w = value.abs().max(self.scale(ci)).max(self.atol[ci] / rtol);
        if w > 0.0 && w.is_finite() {
            w
        } else {
            1.0
        }
    }

    /// Accepts `value` with the local error estimate `defect` for connection `ci`.
    #[inline]
    pub fn accept(&mut self, ci: usize, value: f64, defect: f64) {
        let s = &mut self.seen[ci];
        let a = value.abs();
        if a > s.peak {
            s.peak = a;
        }
        if defect > s.defect {
            s.defect = defect;
        }
    }

    /// The largest local error estimate accepted for connection `ci`.
    pub fn defect(&self, ci: usize) -> f64 {
        self.seen[ci].defect
    }

    /// The largest local error estimate relative to its connection's scale.
    pub fn relative_defect(&self) -> f64 {
        (0..self.seen.len())
            .filter(|&ci| self.seen[ci].defect > 0.0)
            .map(|ci| self.seen[ci].defect / self.scale(ci))
            .fold(0.0, f64::max)
    }
}
