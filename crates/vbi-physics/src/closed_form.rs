//! Closed-form references: Frýba's undamped moving force and the free damped SDOF decay (seed eq. 11).

use std::f64::consts::PI;

use super::bridge::BridgeParams;

/// Frýba's modal response to a force P moving at v over the undamped beam, entering at t = 0:
/// q_n(t) = 2PL³/(π⁴EI n⁴) · [sin(nΩt) − (α/n) sin(ω_n t)] / (1 − α²/n²), Ω = πv/L, α = Ω/ω_1.
/// Valid while the force is on the span (0 ≤ t ≤ L/v). Resonance (α = n) is excluded.
pub fn fryba_modal(p: &BridgeParams, force: f64, v: f64, n: usize, t: f64) -> f64 {
    let nf = n as f64;
    let big_omega = PI * v / p.length;
    let alpha = big_omega / p.omega(1);
    let amp = 2.0 * force * p.length.powi(3) / (PI.powi(4) * p.ei() * nf.powi(4));
    amp * ((nf * big_omega * t).sin() - alpha / nf * (p.omega(n) * t).sin())
        / (1.0 - alpha * alpha / (nf * nf))
}

/// Frýba's deflection at x (sum over `modes` modes).
pub fn fryba_deflection(p: &BridgeParams, force: f64, v: f64, modes: usize, t: f64, x: f64) -> f64 {
    (1..=modes)
        .map(|n| fryba_modal(p, force, v, n, t) * (n as f64 * PI * x / p.length).sin())
        .sum()
}

/// Free damped SDOF response ẍ + 2a ẋ + ω0² x = 0 from (x0, v0) (seed eq. 11, under-damped).
pub fn free_decay(omega0_sq: f64, a: f64, x0: f64, v0: f64, t: f64) -> f64 {
    let wd = (omega0_sq - a * a).sqrt();
    (-a * t).exp() * (x0 * (wd * t).cos() + (v0 + a * x0) / wd * (wd * t).sin())
}
