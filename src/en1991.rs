//! EN 1991-2 (and EN 1990 A2) helpers for railway bridge dynamics: damping, frequency limits, dynamic factors, deck acceleration limits.
//!
//! Each formula cites its clause; values are SI with damping ratios as fractions (0.0135 = 1.35 %),
//! frequencies in Hz, speeds in m/s unless the name says km/h.

use crate::error::{Error, Result};

/// Bridge types of EN 1991-2 Table 6.6.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BridgeType {
    /// Steel and composite.
    SteelComposite,
    /// Prestressed concrete.
    PrestressedConcrete,
    /// Filler beam and reinforced concrete.
    FillerBeamReinforcedConcrete,
}

impl BridgeType {
    /// Parses `steel-composite` (or `steel`, `composite`), `prestressed-concrete` (or
    /// `prestressed`), `filler-beam-reinforced-concrete` (or `filler-beam`, `reinforced-concrete`).
    pub fn parse(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "steel-composite" | "steel" | "composite" => Ok(BridgeType::SteelComposite),
            "prestressed-concrete" | "prestressed" => Ok(BridgeType::PrestressedConcrete),
            "filler-beam-reinforced-concrete" | "filler-beam" | "reinforced-concrete" => {
                Ok(BridgeType::FillerBeamReinforcedConcrete)
            }
            other => Err(Error::param(
                "type",
                format!(
                    "unknown bridge type `{other}` (steel-composite, prestressed-concrete, filler-beam-reinforced-concrete)"
                ),
            )),
        }
    }
}

fn check_span(l: f64) -> Result<()> {
    if !(l.is_finite() && l > 0.0) {
        return Err(Error::param("L", format!("must be a span > 0 m, got {l}")));
    }
    Ok(())
}

/// Lower limit of the damping ratio for design, EN 1991-2 Table 6.6 (6.4.6.3.1(1)):
/// steel and composite ζ = 0.5 + 0.125 (20 − L) % for L < 20 m, 0.5 % above; prestressed concrete
/// 1.0 + 0.07 (20 − L) %, 1.0 %; filler beam and reinforced concrete 1.5 + 0.07 (20 − L) %, 1.5 %.
pub fn table_6_6_zeta(kind: BridgeType, span: f64) -> Result<f64> {
    check_span(span)?;
    let short = (20.0 - span).max(0.0);
    let pct = match kind {
        BridgeType::SteelComposite => 0.5 + 0.125 * short,
        BridgeType::PrestressedConcrete => 1.0 + 0.07 * short,
        BridgeType::FillerBeamReinforcedConcrete => 1.5 + 0.07 * short,
    };
    Ok(pct / 100.0)
}

/// Additional damping Δζ for spans L < 30 m with a moving-force model (vehicle–bridge
/// interaction), EN 1991-2 6.4.6.3.1(3), eq. (6.13), Figure 6.15:
/// Δζ = (0.0187 L − 0.00064 L²) / (1 − 0.0441 L − 0.0044 L² + 0.000255 L³) %; 0 for L ≥ 30 m.
pub fn delta_zeta(span: f64) -> Result<f64> {
    check_span(span)?;
    if span >= 30.0 {
        return Ok(0.0);
    }
    let l = span;
    let pct =
        (0.0187 * l - 0.00064 * l * l) / (1.0 - 0.0441 * l - 0.0044 * l * l + 0.000255 * l * l * l);
    Ok(pct.max(0.0) / 100.0)
}

/// Limits of the first natural frequency n0 (Hz) of a simply supported span, EN 1991-2 6.4.4,
/// Figure 6.10, for 4 m ≤ L ≤ 100 m: upper n0 = 94.76 L^−0.748; lower n0 = 80 / L (4 m ≤ L ≤ 20 m)
/// and 23.58 L^−0.592 (20 m < L ≤ 100 m). Returns (lower, upper).
pub fn frequency_limits(span: f64) -> Result<(f64, f64)> {
    check_span(span)?;
    if !(4.0..=100.0).contains(&span) {
        return Err(Error::param(
            "L",
            format!("Figure 6.10 of EN 1991-2 covers 4..=100 m, got {span} m"),
        ));
    }
    let upper = 94.76 * span.powf(-0.748);
    let lower = if span <= 20.0 {
        80.0 / span
    } else {
        23.58 * span.powf(-0.592)
    };
    Ok((lower, upper))
}

/// Whether EN 1991-2 asks for a dynamic analysis of a simple span, by the speed and frequency
/// boxes of the flow chart Figure 6.9 (6.4.4).
#[derive(Clone, Debug, PartialEq)]
pub enum DynamicAnalysis {
    /// Required, with the reason.
    Required(String),
    /// Not required by these criteria (the other boxes of Figure 6.9 — torsion n_T > 1.2 n0,
    /// continuity, Annex F — remain the engineer's to check).
    NotRequired(String),
}

/// The speed and frequency criteria of Figure 6.9: V > 200 km/h, or n0 outside the limits of
/// Figure 6.10 (or a span outside its 4..=100 m), requires a dynamic analysis.
pub fn dynamic_analysis(v_max_kmh: f64, span: f64, n0: f64) -> Result<DynamicAnalysis> {
    if !(v_max_kmh.is_finite() && v_max_kmh > 0.0) {
        return Err(Error::param(
            "v_max",
            format!("must be a speed > 0 km/h, got {v_max_kmh}"),
        ));
    }
    if !(n0.is_finite() && n0 > 0.0) {
        return Err(Error::param(
            "n0",
            format!("must be a frequency > 0 Hz, got {n0}"),
        ));
    }
    check_span(span)?;
    if v_max_kmh > 200.0 {
        return Ok(DynamicAnalysis::Required(format!(
            "V = {v_max_kmh} km/h > 200 km/h (Figure 6.9; Annex F may waive it for some simple spans)"
        )));
    }
    let Ok((lo, hi)) = frequency_limits(span) else {
        return Ok(DynamicAnalysis::Required(format!(
            "L = {span} m is outside the 4..=100 m of Figure 6.10"
        )));
    };
    if n0 < lo || n0 > hi {
        return Ok(DynamicAnalysis::Required(format!(
            "n0 = {n0:.2} Hz is outside the Figure 6.10 limits {lo:.2}..{hi:.2} Hz for L = {span} m"
        )));
    }
    Ok(DynamicAnalysis::NotRequired(format!(
        "V <= 200 km/h and n0 = {n0:.2} Hz within {lo:.2}..{hi:.2} Hz (Figure 6.10)"
    )))
}

/// Dynamic factor φ' of a real train, EN 1991-2 Annex C, eq. (C.2): K = v / (2 L_φ n0),
/// φ' = K / (1 − K + K⁴) for K < 0.76, 1.325 for K ≥ 0.76 (v in m/s, L_φ the determinant length).
pub fn phi_prime(v: f64, l_phi: f64, n0: f64) -> Result<f64> {
    check_dynamic_inputs(v, l_phi, n0)?;
    let k = v / (2.0 * l_phi * n0);
    Ok(if k < 0.76 {
        k / (1.0 - k + k.powi(4))
    } else {
        1.325
    })
}

/// Track-irregularity part φ'' of a real train's dynamic factor, EN 1991-2 Annex C, eq. (C.4):
/// φ'' = α/100 [56 e^{−(L_φ/10)²} + 50 (L_φ n0 / 80 − 1) e^{−(L_φ/20)²}], α = v/22 for
/// v ≤ 22 m/s and 1 above, φ'' ≥ 0.
pub fn phi_double_prime(v: f64, l_phi: f64, n0: f64) -> Result<f64> {
    check_dynamic_inputs(v, l_phi, n0)?;
    let alpha = if v <= 22.0 { v / 22.0 } else { 1.0 };
    let a = (l_phi / 10.0).powi(2);
    let b = (l_phi / 20.0).powi(2);
    let phi = alpha / 100.0 * (56.0 * (-a).exp() + 50.0 * (l_phi * n0 / 80.0 - 1.0) * (-b).exp());
    Ok(phi.max(0.0))
}

/// Maintenance of the track for the real-train dynamic factor 1 + φ (Annex C, eq. (C.1)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Maintenance {
    /// Carefully maintained track: 1 + φ = 1 + φ' + φ''/2.
    Careful,
    /// Standard maintenance: 1 + φ = 1 + φ' + φ''.
    Standard,
}

/// 1 + φ of a real train, EN 1991-2 Annex C, eq. (C.1).
pub fn real_train_factor(v: f64, l_phi: f64, n0: f64, m: Maintenance) -> Result<f64> {
    let p1 = phi_prime(v, l_phi, n0)?;
    let p2 = phi_double_prime(v, l_phi, n0)?;
    Ok(match m {
        Maintenance::Careful => 1.0 + p1 + 0.5 * p2,
        Maintenance::Standard => 1.0 + p1 + p2,
    })
}

/// φ'_dyn = max |y_dyn / y_stat| − 1 of a dynamic analysis, EN 1991-2 6.4.6.5(3), eq. (6.14):
/// the sweep's DAF − 1.
pub fn phi_dyn_prime(daf: f64) -> f64 {
    daf - 1.0
}

fn check_dynamic_inputs(v: f64, l_phi: f64, n0: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(Error::param(
            "v",
            format!("must be a speed >= 0 m/s, got {v}"),
        ));
    }
    if !(l_phi.is_finite() && l_phi > 0.0) {
        return Err(Error::param(
            "L_phi",
            format!("must be a determinant length > 0 m, got {l_phi}"),
        ));
    }
    if !(n0.is_finite() && n0 > 0.0) {
        return Err(Error::param(
            "n0",
            format!("must be a frequency > 0 Hz, got {n0}"),
        ));
    }
    Ok(())
}

/// Deck types of EN 1990 A2.4.4.2.1(4)P and their peak deck acceleration limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Deck {
    /// Ballasted track: γ_bt = 3.5 m/s².
    Ballasted,
    /// Direct fastened (slab) track: γ_df = 5 m/s².
    Slab,
}

impl Deck {
    /// The peak deck acceleration limit (m/s²), EN 1990 A2.4.4.2.1(4)P.
    pub fn acceleration_limit(self) -> f64 {
        match self {
            Deck::Ballasted => 3.5,
            Deck::Slab => 5.0,
        }
    }
}

/// The highest frequency the deck acceleration check considers, EN 1990 A2.4.4.2.1(4)P: the
/// greatest of `base` (30 Hz), 1.5 f1 and f3.
pub fn max_frequency(base: f64, f1: f64, f3: f64) -> f64 {
    base.max(1.5 * f1).max(f3)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1e-300)
    }

    #[test]
    fn table_6_6_by_hand() {
        // L = 15 m: 20 − L = 5. Steel 0.5 + 0.625 = 1.125 %; prestressed 1.0 + 0.35 = 1.35 %
        // (the sweep issue's bridge); filler beam 1.5 + 0.35 = 1.85 %. L = 25 m: the plateaus.
        let z = |k, l| table_6_6_zeta(k, l).unwrap();
        assert!(close(z(BridgeType::SteelComposite, 15.0), 0.01125, 1e-12));
        assert!(close(
            z(BridgeType::PrestressedConcrete, 15.0),
            0.0135,
            1e-12
        ));
        assert!(close(
            z(BridgeType::FillerBeamReinforcedConcrete, 15.0),
            0.0185,
            1e-12
        ));
        assert_eq!(z(BridgeType::SteelComposite, 25.0), 0.005);
        assert_eq!(z(BridgeType::PrestressedConcrete, 25.0), 0.01);
        assert_eq!(z(BridgeType::FillerBeamReinforcedConcrete, 20.0), 0.015);
        assert_eq!(
            BridgeType::parse("Prestressed").unwrap(),
            BridgeType::PrestressedConcrete
        );
        assert!(BridgeType::parse("timber")
            .unwrap_err()
            .to_string()
            .contains("type"));
        assert!(table_6_6_zeta(BridgeType::SteelComposite, -1.0).is_err());
    }

    #[test]
    fn delta_zeta_by_hand() {
        // L = 15: numerator 0.2805 − 0.144 = 0.1365; denominator 1 − 0.6615 − 0.99 + 0.860625
        // = 0.209125; Δζ = 0.65272 %. L = 10: 0.123 / 0.374 = 0.32888 %. L ≥ 30: none.
        assert!(close(
            delta_zeta(15.0).unwrap(),
            0.1365 / 0.209125 / 100.0,
            1e-12
        ));
        assert!(close(delta_zeta(15.0).unwrap(), 0.0065272, 1e-4));
        assert!(close(
            delta_zeta(10.0).unwrap(),
            0.123 / 0.374 / 100.0,
            1e-12
        ));
        assert_eq!(delta_zeta(30.0).unwrap(), 0.0);
        assert_eq!(delta_zeta(45.0).unwrap(), 0.0);
    }

    #[test]
    fn frequency_limits_by_hand() {
        // L = 15: upper 94.76 · 15^−0.748 = 94.76 · e^(−0.748 · 2.70805) = 94.76 · 0.131911
        // = 12.500 Hz; lower 80 / 15 = 5.333 Hz. L = 30: 23.58 · 30^−0.592 = 3.148 Hz,
        // 94.76 · 30^−0.748 = 7.443 Hz.
        let (lo, hi) = frequency_limits(15.0).unwrap();
        assert!(
            close(lo, 80.0 / 15.0, 1e-12) && close(hi, 12.5000, 1e-5),
            "{lo} {hi}"
        );
        let (lo, hi) = frequency_limits(30.0).unwrap();
        assert!(
            close(lo, 3.14839, 1e-5) && close(hi, 7.44283, 1e-5),
            "{lo} {hi}"
        );
        assert!(frequency_limits(3.0).is_err() && frequency_limits(120.0).is_err());
        // The sweep issue's bridge: f1 = 6 Hz within 5.33..12.50, but 420 km/h needs a dynamic
        // analysis anyway; at 160 km/h it does not by these criteria; 5 Hz is below the limit.
        let d = |v, n0| dynamic_analysis(v, 15.0, n0).unwrap();
        assert!(matches!(d(420.0, 6.0), DynamicAnalysis::Required(_)));
        assert!(matches!(d(160.0, 6.0), DynamicAnalysis::NotRequired(_)));
        assert!(matches!(d(160.0, 5.0), DynamicAnalysis::Required(r) if r.contains("Figure 6.10")));
        assert!(matches!(
            dynamic_analysis(160.0, 2.0, 6.0).unwrap(),
            DynamicAnalysis::Required(r) if r.contains("outside")
        ));
    }

    #[test]
    fn annex_c_by_hand() {
        // v = 50 m/s, L_φ = 15 m, n0 = 6 Hz: K = 50 / 180 = 0.277778; φ' = K / (1 − K + K⁴) =
        // 0.277778 / 0.728176 = 0.381471. φ'' = (56 e^−2.25 + 50 (1.125 − 1) e^−0.5625) / 100
        // = (56 · 0.105399 + 6.25 · 0.569783) / 100 = 0.094635; at 11 m/s α = 0.5 halves it.
        assert!(close(phi_prime(50.0, 15.0, 6.0).unwrap(), 0.381471, 1e-5));
        assert_eq!(phi_prime(200.0, 15.0, 6.0).unwrap(), 1.325);
        assert!(close(
            phi_double_prime(50.0, 15.0, 6.0).unwrap(),
            0.094635,
            1e-5
        ));
        assert!(close(
            phi_double_prime(11.0, 15.0, 6.0).unwrap(),
            0.0473175,
            1e-5
        ));
        let careful = real_train_factor(50.0, 15.0, 6.0, Maintenance::Careful).unwrap();
        assert!(close(careful, 1.0 + 0.381471 + 0.0473175, 1e-5));
        let standard = real_train_factor(50.0, 15.0, 6.0, Maintenance::Standard).unwrap();
        assert!(close(standard, 1.0 + 0.381471 + 0.094635, 1e-5));
        assert!(phi_prime(50.0, 0.0, 6.0)
            .unwrap_err()
            .to_string()
            .contains("L_phi"));
        assert_eq!(phi_dyn_prime(1.25), 0.25);
    }

    #[test]
    fn deck_limits_and_frequency_range() {
        assert_eq!(Deck::Ballasted.acceleration_limit(), 3.5);
        assert_eq!(Deck::Slab.acceleration_limit(), 5.0);
        // f1 = 6 Hz, f3 = 54 Hz: the third mode sets the range; f1 = 25 Hz: 1.5 f1 = 37.5 Hz
        // against f3 = 225 Hz.
        assert_eq!(max_frequency(30.0, 6.0, 54.0), 54.0);
        assert_eq!(max_frequency(30.0, 2.0, 18.0), 30.0);
        assert_eq!(max_frequency(30.0, 25.0, 20.0), 37.5);
    }
}
