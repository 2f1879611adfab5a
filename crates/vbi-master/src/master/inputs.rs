//! The inputs of a macro step: one polynomial per connection, sent to the destination before it
//! steps (`fmi2SetReal` of the values that differ from what the FMU holds, then
//! `fmi2SetRealInputDerivatives` of the known orders).

use super::plan::ExchangePlan;
use super::topology::Port;
use super::CoSimSlave;
use vbi_core::Result;

/// An input over a macro step from t_k: u(t_k + τ) = u0 + d[0] τ + d[1] τ²/2, of which the
/// derivatives up to `order` are known (and sent).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct InputPoly {
    pub u0: f64,
    pub d: [f64; 2],
    pub order: usize,
}

impl InputPoly {
    /// u(t_k + τ).
    #[inline]
    pub fn value(&self, tau: f64) -> f64 {
        self.u0 + self.d[0] * tau + 0.5 * self.d[1] * tau * tau
    }
}

/// Send buffers of one component.
#[derive(Clone, Debug, Default)]
struct Buffers {
    vals: Vec<f64>,
    der_vrs: Vec<u32>,
    der_orders: Vec<i32>,
    der_vals: Vec<f64>,
}

/// The input polynomials and how each component receives them.
#[derive(Clone, Debug)]
pub(super) struct Inputs {
    /// One polynomial per connection (for its destination's input).
    pub poly: Vec<InputPoly>,
    buffers: Vec<Buffers>,
    /// Per component: compare the values with what the FMU holds and set those that differ.
    /// When false, the exchange has just set every input of the component to the value of its
    /// polynomial (a dependency plan, no held new value), so nothing is compared.
    check_values: Vec<bool>,
    /// Per component: anything to send at all (values to check or derivatives, order p > 0).
    sends: Vec<bool>,
}

impl Inputs {
    /// Buffers for `ports` with input derivatives up to order `p`; `check_values` per component.
    pub fn new(ports: &[Port], n_conns: usize, p: usize, check_values: Vec<bool>) -> Self {
        let buffers = ports
            .iter()
            .map(|port| {
                let n = port.in_vrs.len();
                Buffers {
                    vals: vec![0.0; n],
                    der_vrs: vec![0; n * p],
                    der_orders: vec![0; n * p],
                    der_vals: vec![0.0; n * p],
                }
            })
            .collect();
        let sends = ports
            .iter()
            .zip(&check_values)
            .map(|(port, &check)| !port.in_vrs.is_empty() && (check || p > 0))
            .collect();
        Inputs {
            poly: vec![InputPoly::default(); n_conns],
            buffers,
            check_values,
            sends,
        }
    }

    /// True when component `c` gets anything before its step.
    #[inline]
    pub fn sends(&self, c: usize) -> bool {
        self.sends[c]
    }

    /// Sends component `c`'s polynomials to `slave`: the values that differ from those it holds
    /// (all inputs in one `fmi2SetReal`; a set clears input derivatives), then the derivatives.
    /// Only the orders the polynomial knows are sent: an FMU told "derivative = 0" may treat that
    /// differently from "no derivative" (the Bridge then ignores `contact.vx`).
    #[inline(always)]
    pub fn send<S: CoSimSlave>(
        &mut self,
        c: usize,
        port: &Port,
        plan: &mut ExchangePlan,
        slave: &mut S,
    ) -> Result<()> {
        let b = &mut self.buffers[c];
        if self.check_values[c] {
            let mut changed = false;
            for (slot, (v, &ci)) in b.vals.iter_mut().zip(&port.in_conn).enumerate() {
                *v = self.poly[ci].u0;
                changed |= v.to_bits() != plan.held(c, slot).to_bits();
            }
            if changed {
                slave.set_real(&port.in_vrs, &b.vals)?;
                plan.set_held(c, &b.vals);
            }
        }
        let mut n = 0;
        for (&ci, &vr) in port.in_conn.iter().zip(&port.in_vrs) {
            let poly = &self.poly[ci];
            for k in 0..poly.order {
                b.der_vrs[n] = vr;
                b.der_orders[n] = k as i32 + 1;
                b.der_vals[n] = poly.d[k];
                n += 1;
            }
        }
        if n > 0 {
            slave.set_real_input_derivatives(
                &b.der_vrs[..n],
                &b.der_orders[..n],
                &b.der_vals[..n],
            )?;
        }
        Ok(())
    }
}
