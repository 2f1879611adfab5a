//! The RailCar FMU: the 10-DOF rail vehicle of [`vbi_physics::RailCarParams`] on four moving
//! contacts, advanced exactly by [`vbi_physics::RailCarStepper`]: its variable table and glue.
//!
//! Inputs `contact[k].w`, `contact[k].v` (the rail deflection under wheelset k and its total time
//! derivative, k = 1..4), outputs `contact[k].F`, `contact[k].x`, `contact[k].vx` (the wheelset's
//! force on the rail, max(0, P_k + k_h (z_wk − w_k)), its position x0 + v t − (L_c + L_t − s_k)
//! and speed), the body's `z_c`, `theta_c`, `a_c`, the bogies' and wheelsets' motions, the
//! number of wheelsets off the rail (`lifted`) and the lift-offs so far (`lift_offs`). Within a
//! step the rail under wheelset k is w_k + ẇ_k τ + ẅ_k τ²/2, ẇ_k the derivative of
//! `contact[k].w` set by the importer or else `contact[k].v` (the rate the Bridge reports), ẅ_k
//! likewise; a lift-off or touch-down is located inside the step and logged with its time.

use crate::adapter::{Ctx, Glue, LogLine, Mask, Params, StepRecord, TableModel};
use crate::model::InputPoly;
use crate::variables::{Check, Table, Variable};
use vbi_core::{Error, Result};
use vbi_physics::railcar::{N_DOF, N_WHEELS, WHEEL_DOF};
use vbi_physics::railcar_step::{RailPoly, N_STATE};
use vbi_physics::{RailCarParams, RailCarStepper};

pub const VR_M_C: u32 = 0;
pub const VR_J_C: u32 = 1;
pub const VR_M_B: u32 = 2;
pub const VR_J_B: u32 = 3;
pub const VR_M_W: u32 = 4;
pub const VR_K1: u32 = 5;
pub const VR_C1: u32 = 6;
pub const VR_K2: u32 = 7;
pub const VR_C2: u32 = 8;
pub const VR_L_C: u32 = 9;
pub const VR_L_T: u32 = 10;
pub const VR_K_H: u32 = 11;
pub const VR_SPEED: u32 = 12;
pub const VR_X0: u32 = 13;
pub const VR_G: u32 = 14;
/// Body bounce, pitch and bounce acceleration.
pub const VR_Z_C: u32 = 300;
pub const VR_THETA_C: u32 = 301;
pub const VR_A_C: u32 = 302;
/// Lifted wheelsets now, and lift-offs so far.
pub const VR_LIFTED: u32 = 330;
pub const VR_LIFT_OFFS: u32 = 331;

/// Value references of wheelset k (1-based): inputs `[w, v]`, outputs `[F, x, vx]`.
pub fn contact_vrs(k: usize) -> ([u32; 2], [u32; 3]) {
    let o = 10 * (k as u32 - 1);
    ([100 + o, 101 + o], [200 + o, 201 + o, 202 + o])
}

/// Most lift-offs an instance reports as warnings (the rest are counted in `lift_offs` and
/// logged under `logEvents`).
pub const MAX_WARNED_LIFT_OFFS: usize = 20;

const D: RailCarParams = RailCarParams::DEFAULT;

/// One wheelset's rows: inputs w, v; outputs F, x, vx.
macro_rules! wheelset {
    ($k:literal, $w:expr, $v:expr, $f:expr, $x:expr, $vx:expr) => {
        [
            Variable::input(
                concat!("contact[", $k, "].w"),
                $w,
                "m",
                0.0,
                concat!("Rail deflection under wheelset ", $k, ", positive downward"),
            ),
            Variable::input(
                concat!("contact[", $k, "].v"),
                $v,
                "m/s",
                0.0,
                concat!(
                    "Total time derivative of the rail deflection under wheelset ",
                    $k,
                    " (its rate within a step when contact[",
                    $k,
                    "].w has no input derivative)"
                ),
            ),
            Variable::output(
                concat!("contact[", $k, "].F"),
                $f,
                "N",
                concat!(
                    "Force of wheelset ",
                    $k,
                    " on the rail, positive downward: max(0, P + k_h (z_w",
                    $k,
                    " - contact[",
                    $k,
                    "].w)), P = g (M_c/4 + M_b/2 + M_w)"
                ),
                &[concat!("contact[", $k, "].w")],
            ),
            Variable::output(
                concat!("contact[", $k, "].x"),
                $x,
                "m",
                concat!(
                    "Position of wheelset ",
                    $k,
                    ": x0 + v t - (L_c + L_t - s_",
                    $k,
                    ")"
                ),
                &[],
            ),
            Variable::output(
                concat!("contact[", $k, "].vx"),
                $vx,
                "m/s",
                concat!("Speed of wheelset ", $k, ", v"),
                &[],
            ),
        ]
    };
}

const W1: [Variable; 5] = wheelset!(1, 100, 101, 200, 201, 202);
const W2: [Variable; 5] = wheelset!(2, 110, 111, 210, 211, 212);
const W3: [Variable; 5] = wheelset!(3, 120, 121, 220, 221, 222);
const W4: [Variable; 5] = wheelset!(4, 130, 131, 230, 231, 232);

/// Parameters (docs/design.md §2), the four wheelsets' inputs, then the outputs.
pub static VARIABLES: [Variable; 48] = {
    let p = [
        Variable::param("M_c", VR_M_C, "kg", D.m_c, "Body mass").checked(Check::Positive),
        Variable::param("J_c", VR_J_C, "kg.m2", D.j_c, "Body pitch inertia")
            .checked(Check::Positive),
        Variable::param("M_b", VR_M_B, "kg", D.m_b, "Bogie mass").checked(Check::Positive),
        Variable::param("J_b", VR_J_B, "kg.m2", D.j_b, "Bogie pitch inertia")
            .checked(Check::Positive),
        Variable::param("M_w", VR_M_W, "kg", D.m_w, "Wheelset mass").checked(Check::Positive),
        Variable::param("k1", VR_K1, "N/m", D.k1, "Primary stiffness per wheelset")
            .checked(Check::Positive),
        Variable::param("c1", VR_C1, "N.s/m", D.c1, "Primary damping per wheelset")
            .checked(Check::NonNegative),
        Variable::param("k2", VR_K2, "N/m", D.k2, "Secondary stiffness per bogie")
            .checked(Check::Positive),
        Variable::param("c2", VR_C2, "N.s/m", D.c2, "Secondary damping per bogie")
            .checked(Check::NonNegative),
        Variable::param(
            "L_c",
            VR_L_C,
            "m",
            D.l_c,
            "Half distance between the bogie centres",
        )
        .checked(Check::Positive),
        Variable::param(
            "L_t",
            VR_L_T,
            "m",
            D.l_t,
            "Half wheelbase of a bogie (< L_c)",
        )
        .checked(Check::Positive),
        Variable::param(
            "k_h",
            VR_K_H,
            "N/m",
            D.k_h,
            "Contact stiffness per wheelset (linearised Hertz spring)",
        )
        .checked(Check::Positive),
        Variable::param(
            "v",
            VR_SPEED,
            "m/s",
            crate::vehicle::DEFAULT_SPEED,
            "Speed (>= 0)",
        )
        .checked(Check::NonNegative),
        Variable::param("x0", VR_X0, "m", 0.0, "Position of wheelset 1 at t = 0"),
        Variable::param("g", VR_G, "m/s2", 9.81, "Gravity (> 0)").checked(Check::Positive),
    ];
    let body = [
        Variable::output(
            "z_c",
            VR_Z_C,
            "m",
            "Body bounce from static equilibrium, positive downward",
            &[],
        ),
        Variable::output(
            "theta_c",
            VR_THETA_C,
            "rad",
            "Body pitch, positive with the front down",
            &[],
        ),
        Variable::output("a_c", VR_A_C, "m/s2", "Body bounce acceleration", &[]),
        Variable::output("z_b1", 310, "m", "Front bogie bounce", &[]),
        Variable::output("theta_b1", 311, "rad", "Front bogie pitch", &[]),
        Variable::output("z_b2", 312, "m", "Rear bogie bounce", &[]),
        Variable::output("theta_b2", 313, "rad", "Rear bogie pitch", &[]),
        Variable::output("z_w1", 320, "m", "Wheelset 1 bounce", &[]),
        Variable::output("z_w2", 321, "m", "Wheelset 2 bounce", &[]),
        Variable::output("z_w3", 322, "m", "Wheelset 3 bounce", &[]),
        Variable::output("z_w4", 323, "m", "Wheelset 4 bounce", &[]),
        Variable::output(
            "lifted",
            VR_LIFTED,
            "",
            "Wheelsets off the rail now (0..4; contact force 0)",
            &[],
        ),
        Variable::output(
            "lift_offs",
            VR_LIFT_OFFS,
            "",
            "Lift-offs of any wheelset since the start (each logged with its time)",
            &[],
        ),
    ];
    // Inputs of the four wheelsets, then their outputs, then the body's.
    let mut v = [p[0]; 48];
    let mut i = 0;
    while i < p.len() {
        v[i] = p[i];
        i += 1;
    }
    let ws = [W1, W2, W3, W4];
    let mut k = 0;
    while k < N_WHEELS {
        v[15 + 2 * k] = ws[k][0];
        v[16 + 2 * k] = ws[k][1];
        v[23 + 3 * k] = ws[k][2];
        v[24 + 3 * k] = ws[k][3];
        v[25 + 3 * k] = ws[k][4];
        k += 1;
    }
    let mut j = 0;
    while j < body.len() {
        v[35 + j] = body[j];
        j += 1;
    }
    v
};

/// The RailCar's glue: the exact stepper, the motion, and what to log.
pub struct RailCarGlue {
    stepper: RailCarStepper,
    speed: f64,
    x0: f64,
    offsets: [f64; N_WHEELS],
    lift_offs: usize,
    log: Vec<LogLine>,
}

/// The rail polynomials of the inputs `[w_1, v_1, …, w_4, v_4]`: w's own derivatives when set,
/// else the rate `v` (and its derivative).
fn rails(inputs: &[InputPoly]) -> [RailPoly; N_WHEELS] {
    std::array::from_fn(|k| {
        let (w, v) = (&inputs[2 * k], &inputs[2 * k + 1]);
        if w.has_derivatives() {
            [w.value, w.d1_or0(), w.d2_or0()]
        } else {
            [w.value, v.value, v.d1_or0()]
        }
    })
}

impl RailCarGlue {
    /// The stepper (for tests and the monolithic comparison).
    pub fn stepper(&self) -> &RailCarStepper {
        &self.stepper
    }

    /// Log lines for the contact changes of the step that started at `t`.
    fn report(&mut self, t: f64) {
        for e in self.stepper.events() {
            let at = t + e.t;
            if !e.lift_off {
                self.log.push(LogLine::event(format!(
                    "wheelset {} touched down on the rail at t = {at:.9} s",
                    e.wheel + 1
                )));
                continue;
            }
            self.lift_offs += 1;
            let text = format!(
                "wheelset {} lost contact with the rail at t = {at:.9} s (contact force 0 until \
                 it touches down; lift-off {} of this instance)",
                e.wheel + 1,
                self.lift_offs
            );
            if self.lift_offs <= MAX_WARNED_LIFT_OFFS {
                self.log.push(LogLine::warning(text));
                if self.lift_offs == MAX_WARNED_LIFT_OFFS {
                    self.log.push(LogLine::warning(format!(
                        "{MAX_WARNED_LIFT_OFFS} lift-offs reported; further ones are counted in \
                         the output lift_offs and logged under logEvents"
                    )));
                }
            } else {
                self.log.push(LogLine::event(text));
            }
        }
    }
}

impl Glue for RailCarGlue {
    const DIRECTIONAL_DERIVATIVES: bool = true;

    fn build(p: &Params) -> Result<Self> {
        let car = RailCarParams {
            m_c: p.real(VR_M_C),
            j_c: p.real(VR_J_C),
            m_b: p.real(VR_M_B),
            j_b: p.real(VR_J_B),
            m_w: p.real(VR_M_W),
            k1: p.real(VR_K1),
            c1: p.real(VR_C1),
            k2: p.real(VR_K2),
            c2: p.real(VR_C2),
            l_c: p.real(VR_L_C),
            l_t: p.real(VR_L_T),
            k_h: p.real(VR_K_H),
        };
        Ok(RailCarGlue {
            offsets: car.wheel_offsets(),
            stepper: RailCarStepper::new(&car, p.real(VR_G))?,
            speed: p.real(VR_SPEED),
            x0: p.real(VR_X0),
            lift_offs: 0,
            log: Vec::new(),
        })
    }

    /// The wheelsets' `F`, `x`, `vx`, then `z_c`, `theta_c`, `a_c`, the bogies and wheelsets,
    /// `lifted`, `lift_offs`.
    fn outputs(&self, c: &Ctx, _stale: &Mask, out: &mut [f64]) {
        let r = rails(c.inputs);
        let w = r.map(|p| p[0]);
        let f = self.stepper.forces(&w);
        for k in 0..N_WHEELS {
            out[3 * k] = f[k];
            out[3 * k + 1] = self.x0 + self.speed * c.t - self.offsets[k];
            out[3 * k + 2] = self.speed;
        }
        let x = self.stepper.x();
        let a = self.stepper.derivatives(&r)[1][N_DOF];
        let body = &mut out[3 * N_WHEELS..];
        body[..3].copy_from_slice(&[x[0], x[1], a]);
        body[3..3 + N_DOF - 2].copy_from_slice(&x.as_slice()[2..N_DOF]);
        body[N_DOF + 1] = f.iter().filter(|f| **f == 0.0).count() as f64;
        body[N_DOF + 2] = self.lift_offs as f64;
    }

    /// Along the inputs' polynomials: F = k_h (z_w − w) while pressing, the state's derivatives
    /// from the car's equations.
    fn output_derivatives(&self, c: &Ctx, out: &mut [[f64; 2]]) {
        let r = rails(c.inputs);
        let d = self.stepper.derivatives(&r);
        let kh = self.stepper.params().k_h;
        let f = self.stepper.forces(&r.map(|p| p[0]));
        for k in 0..N_WHEELS {
            let i = WHEEL_DOF + k;
            out[3 * k] = if f[k] > 0.0 {
                [kh * (d[1][i] - r[k][1]), kh * (d[2][i] - r[k][2])]
            } else {
                [0.0, 0.0]
            };
            out[3 * k + 1] = [self.speed, 0.0];
            out[3 * k + 2] = [0.0, 0.0];
        }
        let body = &mut out[3 * N_WHEELS..];
        body[0] = [d[1][0], d[2][0]];
        body[1] = [d[1][1], d[2][1]];
        body[2] = [d[2][N_DOF], d[3][N_DOF]];
        for i in 2..N_DOF {
            body[i + 1] = [d[1][i], d[2][i]];
        }
        body[N_DOF + 1] = [0.0, 0.0];
        body[N_DOF + 2] = [0.0, 0.0];
    }

    fn step(&mut self, c: &Ctx, h: f64) -> Result<()> {
        self.stepper.advance(h, &rails(c.inputs))?;
        self.report(c.t);
        Ok(())
    }

    /// Each rail deflection moves to the end of the step along the polynomial the step used
    /// (with the rate `contact[k].v` when `contact[k].w` has no derivative), so that until the
    /// importer sets it again the outputs see the rail the car was stepped over (the force at
    /// the end of a step is consistent with the wheelset's position).
    fn advance_inputs(&mut self, inputs: &mut [InputPoly], h: f64) {
        let r = rails(inputs);
        for (k, p) in r.iter().enumerate() {
            let w = &mut inputs[2 * k];
            if !w.has_derivatives() {
                w.value = p[0] + p[1] * h + 0.5 * p[2] * h * h;
            }
        }
        for i in inputs.iter_mut() {
            i.advance(h);
        }
    }

    fn drain_log(&mut self, out: &mut Vec<LogLine>) {
        out.append(&mut self.log);
    }

    /// The car's 20 states, its contact mode (4 flags) and the lift-off count.
    fn state(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(self.stepper.x().as_slice());
        out.extend(self.stepper.mode().map(|m| m as u8 as f64));
        out.push(self.lift_offs as f64);
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        let bad = || Error::Fmi("FMU state does not fit the RailCar".into());
        if s.len() != N_STATE + N_WHEELS + 1 {
            return Err(bad());
        }
        let (x, rest) = s.split_at(N_STATE);
        let flag = |v: f64| (v == 0.0 || v == 1.0).then_some(v == 1.0);
        let mode: Option<Vec<bool>> = rest[..N_WHEELS].iter().map(|&v| flag(v)).collect();
        let n = rest[N_WHEELS];
        let (Some(mode), true) = (mode, n >= 0.0 && n.fract() == 0.0 && n < 1e15) else {
            return Err(bad());
        };
        self.stepper.set_x(x).map_err(|_| bad())?;
        self.stepper.set_mode(std::array::from_fn(|k| mode[k]));
        self.lift_offs = n as usize;
        Ok(())
    }

    fn state_is_finite(&self) -> bool {
        self.stepper.x().iter().all(|v| v.is_finite())
    }

    /// The car is linear in each contact mode: the step response to the rails shifted by
    /// (δw_k, δv_k) held over the step is the stepper's own step from rest of that shift, in
    /// the mode the step ended in, without the wheel loads ([`RailCarStepper::perturbation`]).
    /// `contact[k].v` acts as the rail's rate where `contact[k].w` had no input derivative over
    /// the step (the rail then ends δw_k + δv_k h off). A wheelset pressing on the rail has
    /// δF_k = k_h (δz_wk − δw_k(h)), a lifted one 0; positions, speeds and the counts do not
    /// depend on the inputs. Before any step: the direct feedthrough δF_k = −k_h δw_k.
    fn directional_derivative(
        &mut self,
        c: &Ctx,
        last: Option<&StepRecord>,
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        let (h, rate) = match last {
            Some(l) => (
                l.h,
                std::array::from_fn(|k| !l.inputs[2 * k].has_derivatives()),
            ),
            None => (0.0, [false; N_WHEELS]),
        };
        let dw: [RailPoly; N_WHEELS] = std::array::from_fn(|k| {
            let dv = if rate[k] { seed[2 * k + 1] } else { 0.0 };
            [seed[2 * k], dv, 0.0]
        });
        let [dx, dxd] = self.stepper.perturbation(h, &dw)?;
        let pressing = match last {
            Some(_) => self.stepper.mode(),
            None => self
                .stepper
                .forces(&rails(c.inputs).map(|p| p[0]))
                .map(|f| f > 0.0),
        };
        let kh = self.stepper.params().k_h;
        out.fill(0.0);
        for k in 0..N_WHEELS {
            if pressing[k] {
                out[3 * k] = kh * (dx[WHEEL_DOF + k] - (dw[k][0] + dw[k][1] * h));
            }
        }
        let body = &mut out[3 * N_WHEELS..];
        body[..3].copy_from_slice(&[dx[0], dx[1], dxd[N_DOF]]);
        body[3..3 + N_DOF - 2].copy_from_slice(&dx.as_slice()[2..N_DOF]);
        Ok(())
    }
}

/// The RailCar FMU model.
pub type RailCarFmu = TableModel<RailCarGlue>;

impl Default for TableModel<RailCarGlue> {
    fn default() -> Self {
        Self::new()
    }
}

impl TableModel<RailCarGlue> {
    /// A fresh RailCar with the table's defaults (docs/design.md's coach at 160 km/h).
    pub fn new() -> Self {
        TableModel::from_table(Table(&VARIABLES)).expect("the default RailCar is valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Model;

    fn vr(name: &str) -> u32 {
        Table(&VARIABLES).vr(name)
    }

    #[test]
    fn the_table_has_the_contract_names_and_direct_dependencies() {
        let t = Table(&VARIABLES);
        for name in [
            "M_c",
            "J_c",
            "M_b",
            "J_b",
            "M_w",
            "k1",
            "c1",
            "k2",
            "c2",
            "L_c",
            "L_t",
            "k_h",
            "v",
            "x0",
            "g",
            "z_c",
            "theta_c",
            "a_c",
            "lifted",
            "lift_offs",
        ] {
            assert!(t.by_name(name).is_some(), "{name}");
        }
        for k in 1..=4 {
            let ([w, v], [f, x, vx]) = contact_vrs(k);
            assert_eq!(t.vr(&format!("contact[{k}].w")), w);
            assert_eq!(t.vr(&format!("contact[{k}].v")), v);
            assert_eq!(t.vr(&format!("contact[{k}].x")), x);
            assert_eq!(t.vr(&format!("contact[{k}].vx")), vx);
            let fv = t.by_vr(f).unwrap();
            assert_eq!(fv.name, format!("contact[{k}].F"));
            assert_eq!(fv.depends_on, [format!("contact[{k}].w").as_str()]);
        }
        let mut vrs: Vec<u32> = t.vars().iter().map(|v| v.vr).collect();
        vrs.sort();
        vrs.dedup();
        assert_eq!(vrs.len(), VARIABLES.len(), "duplicate value references");
    }

    #[test]
    fn at_rest_on_rigid_track_every_wheelset_carries_its_static_load() {
        let mut m = RailCarFmu::new();
        for _ in 0..50 {
            m.do_step(0.01).unwrap();
        }
        let p = RailCarParams::default().static_load(9.81);
        for k in 1..=4 {
            let f = m.get_real(contact_vrs(k).1[0]).unwrap();
            assert!((f - p).abs() < 1e-6 * p, "{k}: {f}");
        }
        assert_eq!(m.get_real(vr("z_c")).unwrap(), 0.0);
        // Wheelset 4 is 2 (L_c + L_t) = 20 m behind wheelset 1.
        let x1 = m.get_real(vr("contact[1].x")).unwrap();
        let x4 = m.get_real(vr("contact[4].x")).unwrap();
        assert!((x1 - x4 - 20.0).abs() < 1e-12 && (x1 - 0.5 * 160.0 / 3.6).abs() < 1e-9);
    }

    #[test]
    fn output_derivatives_match_finite_differences() {
        let mut m = RailCarFmu::new();
        let rails = [(2e-5, 1e-4), (1e-5, -2e-4), (0.0, 3e-4), (-1e-5, 0.0)];
        for (k, (w, v)) in rails.iter().enumerate() {
            let ([vw, vv], _) = contact_vrs(k + 1);
            m.set_real(vw, *w).unwrap();
            m.set_real(vv, *v).unwrap();
        }
        for _ in 0..5 {
            m.do_step(0.002).unwrap();
        }
        for (k, (_, v)) in rails.iter().enumerate() {
            let ([vw, vv], _) = contact_vrs(k + 1);
            m.set_input_derivative(vw, 1, *v).unwrap();
            m.set_input_derivative(vw, 2, 1e-3).unwrap();
            m.set_input_derivative(vv, 1, 1e-3).unwrap();
        }
        let outs: Vec<u32> = [
            "contact[2].F",
            "contact[1].x",
            "z_c",
            "theta_c",
            "a_c",
            "z_w3",
        ]
        .iter()
        .map(|n| vr(n))
        .collect();
        let y = |h: f64| -> Vec<f64> {
            let mut c = RailCarFmu::new();
            c.restore(&m.snapshot()).unwrap();
            if h > 0.0 {
                c.do_step(h).unwrap();
            }
            outs.iter().map(|&r| c.get_real(r).unwrap()).collect()
        };
        let h = 2e-7;
        let (y0, y1, y2) = (y(0.0), y(h), y(2.0 * h));
        for (i, &o) in outs.iter().enumerate() {
            let d1 = m.output_derivative(o, 1).unwrap();
            let fd = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
            let ulp = 50.0 * f64::EPSILON * y0[i].abs().max(1e-12) / h;
            assert!(
                (fd - d1).abs() <= 1e-5 * d1.abs() + ulp,
                "vr {o}: {fd} vs {d1}"
            );
        }
    }

    #[test]
    fn a_dropping_rail_lifts_a_wheelset_off_and_it_is_logged_with_its_time() {
        let mut m = RailCarFmu::new();
        let ([w, _], [f, _, _]) = contact_vrs(2);
        // The rail under wheelset 2 drops by 1 mm at once: far more than the 54 µm the
        // contact spring is compressed by.
        m.set_real(w, 1e-3).unwrap();
        m.do_step(0.001).unwrap();
        let mut log = Vec::new();
        m.drain_log(&mut log);
        assert!(
            log.iter().any(|l| l.warning
                && l.text.contains("wheelset 2 lost contact")
                && l.text.contains("t = 0.0")),
            "{log:?}"
        );
        assert_eq!(m.get_real(f).unwrap(), 0.0);
        assert_eq!(m.get_real(vr("lifted")).unwrap(), 1.0);
        assert_eq!(m.get_real(vr("lift_offs")).unwrap(), 1.0);
        // The FMU state keeps the mode and the count (Debug text: an unset input derivative is
        // NaN in the snapshot).
        let snap = m.snapshot();
        let mut c = RailCarFmu::new();
        c.restore(&snap).unwrap();
        assert_eq!(format!("{:?}", c.snapshot()), format!("{snap:?}"));
    }

    #[test]
    fn bogies_that_overlap_are_a_conflict_naming_l_t() {
        let mut m = RailCarFmu::new();
        m.set_real(VR_L_T, 9.0).unwrap();
        let e = m.ready().unwrap_err().to_string();
        assert!(e.contains("`L_t`"), "{e}");
        assert!(m.check_real(VR_M_C, -1.0).is_err());
        assert!(m.check_real(VR_G, 0.0).is_err());
    }
}
