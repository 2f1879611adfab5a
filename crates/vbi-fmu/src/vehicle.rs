//! The Vehicle FMU: the sprung mass of [`vbi_physics::VehicleParams`] moving at constant speed,
//! driven by the bridge's contact deflection (`contact.w`, `contact.v`), exact body step: its
//! variable table and the glue over [`vbi_physics::VehicleStepper`]; with a wheel (both `m_w` and
//! `k_h` positive) over [`vbi_physics::WheelStepper`], the body and wheel stepped exactly under
//! the input polynomial, the unilateral contact switched at its roots, each loss and return of
//! contact logged with its time (`logEvents`) and counted (`lift_off_count`, `in_contact`).

use crate::adapter::{Ctx, Glue, Mask, Params, StepRecord, TableModel};
use crate::model::InputPoly;
use crate::variables::{Check, Table, Variable};
use vbi_core::{Error, Result};
use vbi_physics::{VehicleParams, VehicleStepper, WheelState, WheelStepper};

pub const VR_MASS: u32 = 0;
pub const VR_K: u32 = 1;
pub const VR_C: u32 = 2;
pub const VR_SPEED: u32 = 3;
pub const VR_X0: u32 = 4;
pub const VR_G: u32 = 5;
pub const VR_MW: u32 = 6;
pub const VR_KH: u32 = 7;
pub const VR_W: u32 = 10;
pub const VR_V: u32 = 11;
pub const VR_F: u32 = 20;
pub const VR_X: u32 = 21;
pub const VR_VX: u32 = 22;
pub const VR_U: u32 = 23;
pub const VR_UD: u32 = 24;
pub const VR_A: u32 = 25;
// The wheel's outputs from 31 (26..=30 stay free: tests use 26 as an unknown value reference).
pub const VR_Z: u32 = 31;
pub const VR_ZD: u32 = 32;
pub const VR_AIRBORNE: u32 = 33;
pub const VR_LIFT_OFFS: u32 = 34;
pub const VR_IN_CONTACT: u32 = 35;

/// The seed's speed, 160 km/h in m/s.
pub const DEFAULT_SPEED: f64 = 160.0 / 3.6;

/// The Vehicle's variables (docs/design.md §2, plus `ud` and the wheel's).
pub static VARIABLES: &[Variable] = &[
    Variable::param("M", VR_MASS, "kg", 17_000.0, "Sprung mass").checked(Check::Positive),
    Variable::param("k", VR_K, "N/m", 2762.95e3, "Suspension stiffness").checked(Check::Positive),
    Variable::param("c", VR_C, "N.s/m", 20.762e3, "Suspension damping").checked(Check::NonNegative),
    Variable::param("v", VR_SPEED, "m/s", DEFAULT_SPEED, "Vehicle speed (>= 0)")
        .checked(Check::NonNegative),
    Variable::param("x0", VR_X0, "m", 0.0, "Contact position at t = 0"),
    Variable::param("g", VR_G, "m/s2", 9.81, "Gravity").checked(Check::NonNegative),
    Variable::param(
        "m_w",
        VR_MW,
        "kg",
        0.0,
        "Wheel (unsprung) mass; 0 with k_h = 0: no wheel (the seed's sprung mass)",
    )
    .checked(Check::NonNegative),
    Variable::param(
        "k_h",
        VR_KH,
        "N/m",
        0.0,
        "Wheel-rail contact stiffness (linearised Hertz, unilateral); > 0 together with m_w",
    )
    .checked(Check::NonNegative),
    Variable::input(
        "contact.w",
        VR_W,
        "m",
        0.0,
        "Track deflection under the contact, positive downward",
    ),
    Variable::input(
        "contact.v",
        VR_V,
        "m/s",
        0.0,
        "Total time derivative of the track deflection under the contact (unused with a wheel)",
    ),
    Variable::output(
        "contact.F",
        VR_F,
        "N",
        "Force on the track, positive downward: M g + c (ud - contact.v) + k (u - contact.w); \
         with a wheel max(0, (M + m_w) g + k_h (z - contact.w))",
        &["contact.w", "contact.v"],
    ),
    Variable::output("contact.x", VR_X, "m", "Contact position x0 + v t", &[]),
    Variable::output("contact.vx", VR_VX, "m/s", "Contact speed v", &[]),
    Variable::output(
        "u",
        VR_U,
        "m",
        "Body displacement from static equilibrium, positive downward",
        &[],
    ),
    Variable::output("ud", VR_UD, "m/s", "Body velocity", &[]),
    Variable::output(
        "a",
        VR_A,
        "m/s2",
        "Body acceleration",
        &["contact.w", "contact.v"],
    ),
    Variable::output(
        "z",
        VR_Z,
        "m",
        "Wheel displacement from static equilibrium, positive downward (contact.w without a wheel)",
        &["contact.w"],
    ),
    Variable::output(
        "zd",
        VR_ZD,
        "m/s",
        "Wheel velocity (contact.v without a wheel)",
        &["contact.v"],
    ),
    Variable::output(
        "airborne_time",
        VR_AIRBORNE,
        "s",
        "Time the wheel has spent out of contact so far",
        &[],
    ),
    Variable::int_output(
        "lift_off_count",
        VR_LIFT_OFFS,
        "Number of losses of wheel-rail contact so far",
    ),
    Variable::int_output(
        "in_contact",
        VR_IN_CONTACT,
        "1 while the wheel is on the track, 0 while it is in the air",
    ),
];

/// The wheel's contact record: flights so far and the time of the current one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Flights {
    lift_offs: u32,
    /// Time in the air over the completed flights (s).
    airborne: f64,
    /// Start of the current flight (while in the air).
    since: f64,
}

/// The vehicle's body: the sprung mass, or body and wheel (one per instance: the size difference
/// of the variants costs nothing worth a box).
#[allow(clippy::large_enum_variant)]
enum Body {
    Sprung {
        stepper: VehicleStepper,
        u: f64,
        ud: f64,
    },
    Wheel {
        stepper: WheelStepper,
        s: WheelState,
        flights: Flights,
    },
}

/// The Vehicle's physics glue: the body and its exact stepper.
pub struct VehicleGlue {
    params: VehicleParams,
    speed: f64,
    x0: f64,
    g: f64,
    body: Body,
    /// Log lines of the contact changes in the last step.
    events: Vec<String>,
}

impl VehicleGlue {
    /// Body and wheel displacements and rates (u, u̇, z, ż; z = contact.w without a wheel).
    fn kinematics(&self, w: f64, v: f64) -> [f64; 4] {
        match &self.body {
            Body::Sprung { u, ud, .. } => [*u, *ud, w, v],
            Body::Wheel { s, .. } => [s.u, s.ud, s.z, s.zd],
        }
    }
}

impl Glue for VehicleGlue {
    const DIRECTIONAL_DERIVATIVES: bool = true;

    fn build(p: &Params) -> Result<Self> {
        let params = VehicleParams {
            mass: p.real(VR_MASS),
            stiffness: p.real(VR_K),
            damping: p.real(VR_C),
            wheel_mass: p.real(VR_MW),
            contact_stiffness: p.real(VR_KH),
        };
        params.validate("")?;
        let g = p.real(VR_G);
        let body = if params.has_wheel() {
            Body::Wheel {
                stepper: WheelStepper::new(&params, g)?,
                s: WheelState::default(),
                flights: Flights::default(),
            }
        } else {
            Body::Sprung {
                stepper: VehicleStepper::new(&params),
                u: 0.0,
                ud: 0.0,
            }
        };
        Ok(VehicleGlue {
            body,
            params,
            speed: p.real(VR_SPEED),
            x0: p.real(VR_X0),
            g,
            events: Vec::new(),
        })
    }

    /// `contact.F`, `contact.x`, `contact.vx`, `u`, `ud`, `a`, `z`, `zd`, `airborne_time`.
    #[inline]
    fn outputs(&self, c: &Ctx, _stale: &Mask, out: &mut [f64]) {
        let (w, v) = (c.inputs[0].value, c.inputs[1].value);
        let p = &self.params;
        let [u, ud, z, zd] = self.kinematics(w, v);
        let (force, a, air) = match &self.body {
            Body::Sprung { .. } => (
                p.contact_force(self.g, u, ud, w, v),
                p.acceleration(u, ud, w, v),
                0.0,
            ),
            Body::Wheel {
                stepper,
                s,
                flights,
            } => (
                stepper.force(s, w),
                stepper.accelerations(s, w).0,
                flights.airborne
                    + if s.in_contact {
                        0.0
                    } else {
                        c.t - flights.since
                    },
            ),
        };
        out.copy_from_slice(&[
            force,
            self.x0 + self.speed * c.t,
            self.speed,
            u,
            ud,
            a,
            z,
            zd,
            air,
        ]);
    }

    /// Along the inputs' polynomials (zero derivatives when none were set): F = M g − M ü
    /// without a wheel; with one F = (M + m_w) g + k_h (z − w) in contact (0 in the air).
    fn output_derivatives(&self, c: &Ctx, out: &mut [[f64; 2]]) {
        let poly = |i: &InputPoly| [i.value, i.d1_or0(), i.d2_or0()];
        let (w, v) = (poly(&c.inputs[0]), poly(&c.inputs[1]));
        let common = [[self.speed, 0.0], [0.0, 0.0]];
        match &self.body {
            Body::Sprung { u, ud, .. } => {
                let [a, j, s] = self.params.body_derivatives(*u, *ud, w, v);
                let m = self.params.mass;
                out.copy_from_slice(&[
                    [-m * j, -m * s],
                    common[0],
                    common[1],
                    [*ud, a],
                    [a, j],
                    [j, s],
                    [w[1], w[2]],
                    [v[1], v[2]],
                    [0.0, 0.0],
                ]);
            }
            Body::Wheel { stepper, s, .. } => {
                let d = wheel_derivatives(stepper, s, w);
                out.copy_from_slice(&[
                    d.force,
                    common[0],
                    common[1],
                    [s.ud, d.u[0]],
                    [d.u[0], d.u[1]],
                    [d.u[1], d.u[2]],
                    [s.zd, d.z[0]],
                    [d.z[0], d.z[1]],
                    [if s.in_contact { 0.0 } else { 1.0 }, 0.0],
                ]);
            }
        }
    }

    fn step(&mut self, c: &Ctx, h: f64) -> Result<()> {
        let (w, v) = (c.inputs[0], c.inputs[1]);
        match &mut self.body {
            Body::Sprung { stepper, u, ud } => {
                stepper.advance(u, ud, h, |tau| (w.at(tau), v.at(tau)))
            }
            Body::Wheel {
                stepper,
                s,
                flights,
            } => {
                let events = &mut self.events;
                let poly = [w.value, w.d1_or0(), w.d2_or0()];
                stepper.advance(s, h, poly, &mut |ch| {
                    events.push(flights.record(c.t + ch.tau, ch.lost))
                })
            }
        }
    }

    fn state(&self, out: &mut Vec<f64>) {
        match &self.body {
            Body::Sprung { u, ud, .. } => out.extend([*u, *ud]),
            Body::Wheel { s, flights, .. } => out.extend([
                s.u,
                s.ud,
                s.z,
                s.zd,
                if s.in_contact { 1.0 } else { 0.0 },
                flights.lift_offs as f64,
                flights.airborne,
                flights.since,
            ]),
        }
    }

    fn set_state(&mut self, v: &[f64]) -> Result<()> {
        let bad = || Error::Fmi("FMU state does not fit the Vehicle".into());
        if v.iter().any(|x| !x.is_finite()) {
            return Err(bad());
        }
        match (&mut self.body, v) {
            (Body::Sprung { u, ud, .. }, [a, b]) => (*u, *ud) = (*a, *b),
            (Body::Wheel { s, flights, .. }, [u, ud, z, zd, c, n, air, since])
                if (*c == 0.0 || *c == 1.0) && *n >= 0.0 && n.fract() == 0.0 =>
            {
                *s = WheelState {
                    u: *u,
                    ud: *ud,
                    z: *z,
                    zd: *zd,
                    in_contact: *c == 1.0,
                };
                *flights = Flights {
                    lift_offs: *n as u32,
                    airborne: *air,
                    since: *since,
                };
            }
            _ => return Err(bad()),
        }
        Ok(())
    }

    fn state_is_finite(&self) -> bool {
        match &self.body {
            Body::Sprung { u, ud, .. } => u.is_finite() && ud.is_finite(),
            Body::Wheel { s, .. } => s.is_finite(),
        }
    }

    /// `lift_off_count`, `in_contact`.
    fn integer_output(&self, i: usize) -> i32 {
        match (&self.body, i) {
            (Body::Wheel { flights, .. }, 0) => flights.lift_offs.min(i32::MAX as u32) as i32,
            (Body::Wheel { s, .. }, _) => i32::from(s.in_contact),
            (Body::Sprung { .. }, 0) => 0,
            (Body::Sprung { .. }, _) => 1,
        }
    }

    fn drain_events(&mut self, sink: &mut dyn FnMut(&str)) {
        for m in self.events.drain(..) {
            sink(&m);
        }
    }

    /// The body is linear (with a wheel: on each side of the unilateral contact): the step
    /// response to `contact.w`, `contact.v` shifted by (δw, δv) is the body's own exact step from
    /// rest under (δw, δv) (gravity is a constant load and drops out), its outputs those of the
    /// perturbation. Sprung mass: δF = c (δu̇ − δv) + k (δu − δw), δa = −δF / M, δz = δw,
    /// δż = δv. With a wheel, on the side the step ended on (in contact: δF = k_h (δz − δw); in
    /// the air nothing responds); `contact.v` does not act on it. Position, speed and airborne
    /// time do not depend on the inputs.
    fn directional_derivative(
        &mut self,
        _c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        let (dw, dv) = (seed[0], seed[1]);
        let p = &self.params;
        match &mut self.body {
            Body::Sprung { stepper, .. } => {
                let (mut du, mut dud) = (0.0, 0.0);
                if let Some(l) = last {
                    stepper.advance(&mut du, &mut dud, l.h, |_| (dw, dv))?;
                }
                let df = p.suspension_force(du, dud, dw, dv);
                out.copy_from_slice(&[df, 0.0, 0.0, du, dud, -df / p.mass, dw, dv, 0.0]);
            }
            Body::Wheel { stepper, s, .. } => {
                let contact = s.in_contact;
                let [du, dud, dz, dzd] = match last {
                    Some(l) => stepper.perturbation(contact, l.h, dw),
                    None => [0.0; 4],
                };
                let df = match contact {
                    true => p.contact_stiffness * (dz - dw),
                    false => 0.0,
                };
                let da = -(p.stiffness * (du - dz) + p.damping * (dud - dzd)) / p.mass;
                out.copy_from_slice(&[df, 0.0, 0.0, du, dud, da, dz, dzd, 0.0]);
            }
        }
        Ok(())
    }
}

impl Flights {
    /// Records a loss (`lost`) or return of contact at `t`; the log line.
    fn record(&mut self, t: f64, lost: bool) -> String {
        if lost {
            self.lift_offs += 1;
            self.since = t;
            format!(
                "wheel lost contact at t = {t:.9} s (lift-off {})",
                self.lift_offs
            )
        } else {
            let flight = t - self.since;
            self.airborne += flight;
            format!(
                "wheel back in contact at t = {t:.9} s after {:.6} ms in the air",
                flight * 1e3
            )
        }
    }
}

/// Time derivatives of the wheel vehicle's outputs along the track polynomial `w`.
struct WheelDerivatives {
    /// ü, u⃛, u⁗.
    u: [f64; 3],
    /// z̈, z⃛.
    z: [f64; 2],
    /// Ḟ, F̈.
    force: [f64; 2],
}

/// Differentiating M ü = −S, m_w z̈ = S + W − F with S = c (u̇ − ż) + k (u − z) and, in contact,
/// F = W + k_h (z − w) (in the air F = 0).
fn wheel_derivatives(st: &WheelStepper, s: &WheelState, w: [f64; 3]) -> WheelDerivatives {
    let p = st.params();
    let (m, mw, c, k, kh) = (
        p.mass,
        p.wheel_mass,
        p.damping,
        p.stiffness,
        if s.in_contact {
            p.contact_stiffness
        } else {
            0.0
        },
    );
    let (a_u, a_z) = st.accelerations(s, w[0]);
    let ds = c * (a_u - a_z) + k * (s.ud - s.zd);
    let j_u = -ds / m;
    let j_z = (ds - kh * (s.zd - w[1])) / mw;
    let dds = c * (j_u - j_z) + k * (a_u - a_z);
    let s_u = -dds / m;
    WheelDerivatives {
        u: [a_u, j_u, s_u],
        z: [a_z, j_z],
        force: [kh * (s.zd - w[1]), kh * (a_z - w[2])],
    }
}

/// The Vehicle FMU model.
pub type VehicleFmu = TableModel<VehicleGlue>;

impl Default for TableModel<VehicleGlue> {
    fn default() -> Self {
        Self::new()
    }
}

impl TableModel<VehicleGlue> {
    /// A fresh Vehicle with the table's defaults (the seed's vehicle at 160 km/h).
    pub fn new() -> Self {
        TableModel::from_table(Table(VARIABLES)).expect("the default Vehicle is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    #[test]
    fn rigid_track_keeps_equilibrium_and_force_is_mg() {
        let mut v = VehicleFmu::new();
        for _ in 0..100 {
            v.do_step(0.01).unwrap();
        }
        assert_eq!(v.get_real(VR_U).unwrap(), 0.0);
        assert!((v.get_real(VR_F).unwrap() - 17_000.0 * 9.81).abs() < 1e-9);
        assert!((v.get_real(VR_X).unwrap() - DEFAULT_SPEED).abs() < 1e-12);
    }

    #[test]
    fn output_derivatives_match_finite_differences() {
        let mut v = VehicleFmu::new();
        v.set_real(VR_W, 2e-3).unwrap();
        v.set_real(VR_V, 1e-2).unwrap();
        for _ in 0..10 {
            v.do_step(0.01).unwrap();
        }
        v.set_input_derivative(VR_W, 1, 1e-2).unwrap();
        v.set_input_derivative(VR_W, 2, -0.3).unwrap();
        v.set_input_derivative(VR_V, 1, -0.3).unwrap();
        v.set_input_derivative(VR_V, 2, 2.0).unwrap();
        let vrs = [VR_F, VR_X, VR_U, VR_UD, VR_A];
        let y0: Vec<f64> = vrs.iter().map(|&r| v.get_real(r).unwrap()).collect();
        let eval = |h: f64| -> Vec<f64> {
            let mut c = VehicleFmu::new();
            c.restore(&v.snapshot()).unwrap();
            c.do_step(h).unwrap();
            vrs.iter().map(|&r| c.get_real(r).unwrap()).collect()
        };
        let h = 1e-5;
        let (y1, y2, y3) = (eval(h), eval(2.0 * h), eval(3.0 * h));
        for i in 0..vrs.len() {
            let d1 = v.output_derivative(vrs[i], 1).unwrap();
            let d2 = v.output_derivative(vrs[i], 2).unwrap();
            let fd1 = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
            let fd2 = (2.0 * y0[i] - 5.0 * y1[i] + 4.0 * y2[i] - y3[i]) / (h * h);
            // Round-off floor of the differences: a few ulps of the output over h (h²).
            let ulp = 50.0 * f64::EPSILON * y0[i].abs().max(1e-12);
            assert!(
                (fd1 - d1).abs() <= 1e-4 * d1.abs() + ulp / h,
                "vr {} {fd1} vs {d1}",
                vrs[i]
            );
            assert!(
                (fd2 - d2).abs() <= 1e-3 * d2.abs() + ulp / (h * h),
                "vr {} {fd2} vs {d2}",
                vrs[i]
            );
        }
    }

    /// The Vehicle with the wheel preset (m_w = 2200 kg, k_h = 2.29e9 N/m).
    fn wheel_fmu() -> VehicleFmu {
        let mut v = VehicleFmu::new();
        v.set_real(VR_MW, 2200.0).unwrap();
        v.set_real(VR_KH, 2.29e9).unwrap();
        v
    }

    #[test]
    fn wheel_output_derivatives_match_finite_differences() {
        let mut v = wheel_fmu();
        v.set_real(VR_W, 2e-5).unwrap();
        v.set_input_derivative(VR_W, 1, 4e-3).unwrap();
        for _ in 0..7 {
            v.do_step(1e-3).unwrap();
        }
        assert_eq!(v.get_integer(VR_IN_CONTACT).unwrap(), 1);
        v.set_input_derivative(VR_W, 1, 3e-3).unwrap();
        v.set_input_derivative(VR_W, 2, -0.8).unwrap();
        let vrs = [VR_F, VR_U, VR_UD, VR_A, VR_Z, VR_ZD];
        let y0: Vec<f64> = vrs.iter().map(|&r| v.get_real(r).unwrap()).collect();
        let eval = |h: f64| -> Vec<f64> {
            let mut c = wheel_fmu();
            c.restore(&v.snapshot()).unwrap();
            c.do_step(h).unwrap();
            vrs.iter().map(|&r| c.get_real(r).unwrap()).collect()
        };
        // The contact mode is ~1000 rad/s: differences over 1e-6 s.
        let h = 1e-6;
        let (y1, y2, y3) = (eval(h), eval(2.0 * h), eval(3.0 * h));
        for i in 0..vrs.len() {
            let d1 = v.output_derivative(vrs[i], 1).unwrap();
            let d2 = v.output_derivative(vrs[i], 2).unwrap();
            let fd1 = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
            let fd2 = (2.0 * y0[i] - 5.0 * y1[i] + 4.0 * y2[i] - y3[i]) / (h * h);
            let ulp = 50.0 * f64::EPSILON * y0[i].abs().max(1e-12);
            assert!(
                (fd1 - d1).abs() <= 1e-4 * d1.abs() + ulp / h,
                "vr {} {fd1} vs {d1}",
                vrs[i]
            );
            assert!(
                (fd2 - d2).abs() <= 2e-3 * d2.abs() + ulp / (h * h),
                "vr {} {fd2} vs {d2}",
                vrs[i]
            );
        }
    }

    #[test]
    fn a_track_falling_faster_than_the_wheel_lifts_it_and_the_loss_is_counted_and_logged() {
        let mut v = wheel_fmu();
        let w0 = 17_000.0 * 9.81 + 2200.0 * 9.81;
        assert!((v.get_real(VR_F).unwrap() - w0).abs() < 1e-9 * w0);
        // The track falls with 12 g for 4 ms (the input's second derivative), then stops.
        v.set_input_derivative(VR_W, 2, 12.0 * 9.81).unwrap();
        let mut lines = Vec::new();
        for k in 0..30 {
            if k == 4 {
                // A value set at a later point resets the derivatives: the track stands still.
                let w = v.get_real(VR_W).unwrap();
                v.set_real(VR_W, w).unwrap();
            }
            v.do_step(1e-3).unwrap();
            v.drain_events(&mut |m| lines.push(m.to_string()));
            if v.get_integer(VR_IN_CONTACT).unwrap() == 0 {
                assert_eq!(v.get_real(VR_F).unwrap(), 0.0, "no force in the air");
            }
        }
        let n = v.get_integer(VR_LIFT_OFFS).unwrap();
        assert!(n >= 1, "{lines:?}");
        assert!(
            lines[0].starts_with("wheel lost contact at t = 0.00"),
            "{lines:?}"
        );
        assert!(
            lines.iter().any(|l| l.contains("back in contact")),
            "{lines:?}"
        );
        let air = v.get_real(VR_AIRBORNE).unwrap();
        assert!(air > 0.0 && air < 0.03, "{air}");
        // The flight record is part of the FMU state.
        let mut c = VehicleFmu::new();
        c.restore(&v.snapshot()).unwrap();
        assert_eq!(c.get_integer(VR_LIFT_OFFS).unwrap(), n);
        assert_eq!(c.get_real(VR_AIRBORNE).unwrap(), air);
    }

    #[test]
    fn k_h_without_m_w_is_refused_when_stepping_naming_the_field() {
        let mut v = VehicleFmu::new();
        v.set_real(VR_KH, 2.29e9).unwrap();
        let e = v.do_step(1e-3).unwrap_err().to_string();
        assert!(e.contains("`m_w`"), "{e}");
        // Setting m_w resolves it.
        v.set_real(VR_MW, 2200.0).unwrap();
        v.do_step(1e-3).unwrap();
    }

    #[test]
    fn bad_parameters_are_refused() {
        let v = VehicleFmu::new();
        assert!(v.check_real(VR_MASS, 0.0).is_err());
        assert!(v.check_real(VR_SPEED, -1.0).is_err());
        assert!(v.check_real(99, 1.0).is_err());
    }
}
