//! The FE backend of the Bridge FMU (`n_elements` ≥ 2): the Hermite-element beam in all of its
//! eigenmodes, advanced by the exact modal stepper ([`vbi_physics::FeModalStepper`]).
//!
//! Why modes and not Newmark inside the FMU: with C = α M + β K the FE modes are uncoupled, so each
//! is an exact damped SDOF step under the sampled contact load — the internal error is at round-off
//! level and independent of the macro step, whereas Newmark's O(h²) error (≈ 1e-4 of the peak at
//! the seed's 2 ms) would be of the same order as the co-simulation coupling errors being studied.

use crate::bridge::{BridgeBackend, ContactPath};
use vbi_core::{Error, Result};
use vbi_physics::{BridgeParams, FeModalStepper, FeModes, FeOptions};

/// FE beam in its eigenmodes.
pub struct FeBackend {
    modes: FeModes,
    stepper: FeModalStepper,
    q: Vec<f64>,
    qd: Vec<f64>,
    mid: Vec<f64>,
}

impl FeBackend {
    /// `params.n_modes` is ignored; all 2 N modes of the `elements`-element beam are kept.
    pub fn new(params: &BridgeParams, elements: usize) -> Result<Self> {
        let modes = FeModes::new(
            params,
            &FeOptions {
                elements,
                ..Default::default()
            },
        )?;
        let n = modes.n_modes();
        let mut mid = vec![0.0; n];
        modes.values(0.5 * params.length, &mut mid);
        Ok(FeBackend {
            stepper: FeModalStepper::new(&modes),
            modes,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            mid,
        })
    }

    /// Time derivatives 0..=3 of every φ_n(x(t)) along the path (x⃛ = 0).
    fn shapes_along(&self, x: &[f64; 3]) -> Vec<[f64; 4]> {
        let mut s = vec![[0.0; 4]; self.modes.n_modes()];
        self.modes.shapes(x[0], &mut s);
        let (v, a) = (x[1], x[2]);
        for p in s.iter_mut() {
            *p = [
                p[0],
                p[1] * v,
                p[2] * v * v + p[1] * a,
                p[3] * v * v * v + 3.0 * p[2] * v * a,
            ];
        }
        s
    }

    /// Time derivatives 0..=4 of q_n from the modal equation with the load of `path`.
    fn modal_derivatives(&self, n: usize, p: &[f64; 4], path: &ContactPath) -> [f64; 5] {
        let r = self.modes.damping_rates()[n];
        let w2 = self.modes.omegas()[n].powi(2);
        let f = &path.f;
        let g0 = f[0] * p[0];
        let g1 = f[1] * p[0] + f[0] * p[1];
        let g2 = f[2] * p[0] + 2.0 * f[1] * p[1] + f[0] * p[2];
        let q0 = self.q[n];
        let q1 = self.qd[n];
        let q2 = g0 - r * q1 - w2 * q0;
        let q3 = g1 - r * q2 - w2 * q1;
        let q4 = g2 - r * q3 - w2 * q2;
        [q0, q1, q2, q3, q4]
    }
}

impl BridgeBackend for FeBackend {
    fn contact_derivatives(&self, path: &ContactPath) -> [f64; 4] {
        let mut out = [0.0; 4];
        if !self.modes.beam().on_span(path.x[0]) {
            return out;
        }
        const BINOM: [[f64; 4]; 4] = [
            [1.0, 0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0, 0.0],
            [1.0, 2.0, 1.0, 0.0],
            [1.0, 3.0, 3.0, 1.0],
        ];
        for (n, p) in self.shapes_along(&path.x).iter().enumerate() {
            let q = self.modal_derivatives(n, p, path);
            for (k, o) in out.iter_mut().enumerate() {
                for j in 0..=k {
                    *o += BINOM[k][j] * q[k - j] * p[j];
                }
            }
        }
        out
    }

    fn midspan_derivatives(&self, path: &ContactPath) -> [f64; 5] {
        let mut out = [0.0; 5];
        for (n, p) in self.shapes_along(&path.x).iter().enumerate() {
            let q = self.modal_derivatives(n, p, path);
            for (o, qk) in out.iter_mut().zip(q) {
                *o += qk * self.mid[n];
            }
        }
        out
    }

    fn advance(&mut self, h: f64, path: &ContactPath) {
        self.stepper
            .advance(&self.modes, &mut self.q, &mut self.qd, h, |tau| {
                path.load(tau)
            });
    }

    fn state(&self) -> Vec<f64> {
        let mut s = self.q.clone();
        s.extend_from_slice(&self.qd);
        s
    }

    fn set_state(&mut self, s: &[f64]) -> Result<()> {
        let n = self.q.len();
        if s.len() != 2 * n || s.iter().any(|v| !v.is_finite()) {
            return Err(Error::Fmi(format!(
                "FE bridge state has {} values, expected {} finite ones",
                s.len(),
                2 * n
            )));
        }
        self.q.copy_from_slice(&s[..n]);
        self.qd.copy_from_slice(&s[n..]);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::{
        BridgeFmu, VR_C, VR_F, VR_MID_A, VR_MID_V, VR_MID_W, VR_N_ELEMENTS, VR_N_MODES, VR_V,
        VR_VX, VR_W, VR_X,
    };
    use crate::model::Model;
    use vbi_physics::closed_form::fryba_deflection;
    use vbi_physics::PointLoad;

    const P: f64 = 166_770.0;
    const V: f64 = 160.0 / 3.6;

    fn loaded(elements: i32, c: f64) -> BridgeFmu {
        let mut b = BridgeFmu::new();
        b.set_integer(VR_N_ELEMENTS, elements).unwrap();
        b.set_real(VR_C, c).unwrap();
        b.set_real(VR_F, P).unwrap();
        b.set_real(VR_VX, V).unwrap();
        b
    }

    #[test]
    fn fe_bridge_fmu_under_a_moving_force_is_the_fe_model_and_close_to_fryba() {
        let mut b = loaded(60, 0.0);
        let params = BridgeParams {
            damping: 0.0,
            ..Default::default()
        };
        let modes = FeModes::new(
            &params,
            &FeOptions {
                elements: 60,
                ..Default::default()
            },
        )
        .unwrap();
        let mut st = FeModalStepper::new(&modes);
        let (mut q, mut qd) = (vec![0.0; 120], vec![0.0; 120]);
        let h = 0.005;
        let peak = params.static_midspan(P);
        let (mut t, mut e_model, mut e_fryba) = (0.0, 0.0_f64, 0.0_f64);
        for _ in 0..130 {
            b.do_step(h).unwrap();
            let t0 = t;
            st.advance(&modes, &mut q, &mut qd, h, |s| PointLoad {
                x: V * (t0 + s),
                force: P,
            });
            t += h;
            let w = b.get_real(VR_MID_W).unwrap();
            e_model = e_model.max((w - modes.deflection(&q, 15.0)).abs());
            e_fryba = e_fryba.max((w - fryba_deflection(&params, P, V, 400, t, 15.0)).abs());
        }
        assert!(e_model < 1e-12 * peak, "FMU vs FE modal model: {e_model:e}");
        // 60 elements against the continuous beam (400 modes): element error only.
        assert!(e_fryba < 1e-4 * peak, "FMU vs Fryba: {e_fryba:e}");
        assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 60);
    }

    #[test]
    fn fe_output_derivatives_match_finite_differences() {
        let mut b = loaded(12, 1744.0);
        for _ in 0..20 {
            b.do_step(0.01).unwrap();
        }
        b.set_input_derivative(VR_F, 1, 2.0e5).unwrap();
        b.set_input_derivative(VR_F, 2, -1.0e6).unwrap();
        let vrs = [VR_W, VR_V, VR_MID_W, VR_MID_V, VR_MID_A];
        let d1: Vec<f64> = vrs
            .iter()
            .map(|&v| b.output_derivative(v, 1).unwrap())
            .collect();
        let y0: Vec<f64> = vrs.iter().map(|&v| b.get_real(v).unwrap()).collect();
        let eval = |h: f64| -> Vec<f64> {
            let mut c = BridgeFmu::new();
            c.restore(&b.snapshot()).unwrap();
            c.do_step(h).unwrap();
            vrs.iter().map(|&v| c.get_real(v).unwrap()).collect()
        };
        let h = 1e-6;
        let (y1, y2) = (eval(h), eval(2.0 * h));
        for i in 0..vrs.len() {
            let fd1 = (-3.0 * y0[i] + 4.0 * y1[i] - y2[i]) / (2.0 * h);
            assert!(
                (fd1 - d1[i]).abs() < 1e-3 * d1[i].abs().max(1e-9),
                "vr {}: fd {fd1} vs {}",
                vrs[i],
                d1[i]
            );
        }
        // The contact's deflection rate includes the convective term and agrees with contact.v.
        assert!((b.get_real(VR_V).unwrap() - b.output_derivative(VR_W, 1).unwrap()).abs() < 1e-15);
    }

    #[test]
    fn fe_snapshot_round_trip_continues_bit_identically() {
        let mut a = loaded(10, 1744.0);
        for _ in 0..7 {
            a.do_step(0.013).unwrap();
        }
        let s = a.snapshot();
        assert_eq!(s.ints, vec![1, 10]);
        let mut b = BridgeFmu::new();
        b.restore(&s).unwrap();
        assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 10);
        for _ in 0..5 {
            a.do_step(0.013).unwrap();
            b.do_step(0.013).unwrap();
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.snapshot().reals), bits(&b.snapshot().reals));
        let mut bad = s.clone();
        bad.reals.pop();
        assert!(b.restore(&bad).is_err());
        let mut bad = s;
        bad.ints = vec![1, 1];
        assert!(b.restore(&bad).is_err());
    }

    #[test]
    fn n_elements_is_validated_and_zero_selects_the_modal_backend() {
        let mut b = BridgeFmu::new();
        assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 0);
        for n in [1, -1, 1001, i32::MAX] {
            let e = b.set_integer(VR_N_ELEMENTS, n).unwrap_err().to_string();
            assert!(e.contains("n_elements"), "{e}");
        }
        assert_eq!(b.get_integer(VR_N_ELEMENTS).unwrap(), 0);
        assert!(b.get_real(VR_N_ELEMENTS).is_err());
        // FE with 2 elements, then back to modal: the modal backend follows n_modes again.
        b.set_integer(VR_N_ELEMENTS, 2).unwrap();
        b.set_integer(VR_N_ELEMENTS, 0).unwrap();
        b.set_integer(VR_N_MODES, 3).unwrap();
        assert_eq!(b.snapshot().ints, vec![3, 0]);
        assert_eq!(b.get_real(VR_X).unwrap(), 0.0);
    }
}
