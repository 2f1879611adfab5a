//! The trait every FMU model implements for the generic instance (once, by the table-driven
//! [`TableModel`](crate::adapter::TableModel)), and the input polynomial over a communication step.
//!
//! An input over a step is u(t+τ) = u0 + u1 τ + u2 τ²/2: u0 set by `fmi2SetReal`, u1 and u2 by
//! `fmi2SetRealInputDerivatives` (zero-order hold when none were set). FMI 2.0 sets "inputs and
//! their derivatives with respect to the beginning of a communication step": derivatives set at the
//! current communication point are kept whatever the order of the two calls, and a `fmi2SetReal` at
//! a later point resets derivatives set at an earlier one. `fmi2DoStep` advances the polynomial to
//! the end of the step (value and derivatives), so until the importer sets the input again the FMU
//! sees the input it used during the step.

use crate::variables::Table;
use vbi_core::{Error, Result};

/// One input's value and its optional first and second time derivatives at the step start.
///
/// An absent derivative is held as 0 (with its bit clear in `set`), so the polynomial is read
/// without a branch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputPoly {
    pub value: f64,
    /// The first and second derivatives (0 where not set).
    d: [f64; 2],
    /// Which derivatives are set: bit 0 the first, bit 1 the second.
    set: u8,
    /// A derivative was set at the current communication point (since the last step).
    pub fresh: bool,
}

impl InputPoly {
    pub const fn new(value: f64) -> Self {
        InputPoly {
            value,
            d: [0.0; 2],
            set: 0,
            fresh: false,
        }
    }
    /// Number of reals in [`InputPoly::pack`].
    pub const PACKED: usize = 4;
    /// `fmi2SetReal`: a new value; derivatives from an earlier communication point are reset.
    /// True when the polynomial changed (a new value or reset derivatives).
    #[inline]
    pub fn set(&mut self, v: f64) -> bool {
        let reset = !self.fresh && self.set != 0;
        let changed = reset || self.value.to_bits() != v.to_bits();
        self.value = v;
        if reset {
            (self.d, self.set) = ([0.0; 2], 0);
        }
        changed
    }
    /// `fmi2SetRealInputDerivatives` of order 1 or 2.
    #[inline]
    pub fn set_derivative(&mut self, order: i32, v: f64) -> Result<()> {
        match order {
            1 | 2 => {
                let i = order as usize - 1;
                self.d[i] = v;
                self.set |= 1 << i;
            }
            _ => return Err(bad_order(order)),
        }
        self.fresh = true;
        Ok(())
    }
    /// True when a derivative of either order is set.
    #[inline]
    pub fn has_derivatives(&self) -> bool {
        self.set != 0
    }
    /// The first derivative, if set.
    pub fn d1(&self) -> Option<f64> {
        (self.set & 1 != 0).then_some(self.d[0])
    }
    /// The second derivative, if set.
    pub fn d2(&self) -> Option<f64> {
        (self.set & 2 != 0).then_some(self.d[1])
    }
    #[inline]
    pub fn d1_or0(&self) -> f64 {
        self.d[0]
    }
    #[inline]
    pub fn d2_or0(&self) -> f64 {
        self.d[1]
    }
    /// Value at τ into the step.
    #[inline]
    pub fn at(&self, tau: f64) -> f64 {
        self.value + self.d[0] * tau + 0.5 * self.d[1] * tau * tau
    }
    /// Moves the expansion point to the end of a step of length `h`.
    #[inline]
    pub fn advance(&mut self, h: f64) {
        if self.set != 0 {
            self.value = self.at(h);
            if self.set & 1 != 0 {
                self.d[0] += self.d[1] * h;
            }
        }
        self.fresh = false;
    }
    /// Packs into [`InputPoly::PACKED`] reals; an absent derivative is NaN (a set derivative is
    /// always finite).
    #[inline]
    pub fn pack(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(&self.packed());
    }
    /// The [`InputPoly::PACKED`] reals of [`InputPoly::pack`] (one copy into the snapshot).
    #[inline]
    pub fn packed(&self) -> [f64; Self::PACKED] {
        [
            self.value,
            self.d1().unwrap_or(f64::NAN),
            self.d2().unwrap_or(f64::NAN),
            if self.fresh { 1.0 } else { 0.0 },
        ]
    }
    pub fn unpack(r: &[f64]) -> Result<Self> {
        if r.len() != Self::PACKED || !r[0].is_finite() || !(r[3] == 0.0 || r[3] == 1.0) {
            return Err(Error::Fmi("corrupt input in FMU state".into()));
        }
        let mut p = InputPoly::new(r[0]);
        for (i, &d) in r[1..3].iter().enumerate() {
            if d.is_finite() {
                (p.d[i], p.set) = (d, p.set | 1 << i);
            } else if !d.is_nan() {
                return Err(Error::Fmi("corrupt input in FMU state".into()));
            }
        }
        p.fresh = r[3] == 1.0;
        Ok(p)
    }
}

/// True when every value is finite (one pass without a branch per value: 0 x is ±0 for a
/// finite x and NaN for an infinite or NaN one).
#[inline]
pub fn all_finite(vals: &[f64]) -> bool {
    vals.iter().fold(0.0, |acc, &x| acc + 0.0 * x) == 0.0
}

#[cold]
fn bad_order(order: i32) -> Error {
    Error::Fmi(format!(
        "input derivative order {order} not supported (1 or 2)"
    ))
}

/// A model's restorable content: every parameter, input and state as reals and integers.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelSnapshot {
    #[serde(with = "crate::fmustate::f64_bits")]
    pub reals: Vec<f64>,
    pub ints: Vec<i64>,
}

/// What an FMU model provides to the generic instance (which does the FMI bookkeeping: states,
/// causality and variability checks, finiteness of values, logging).
pub trait Model: Send {
    /// The variable table (the XML is generated from it).
    fn table(&self) -> Table;
    /// Model time (s).
    fn time(&self) -> f64;
    /// Sets the model time (`fmi2SetupExperiment`'s start time).
    fn set_time(&mut self, t: f64);
    /// Value of a Real variable.
    fn get_real(&self, vr: u32) -> Result<f64>;
    /// Checks a finite value for a settable Real variable without applying it.
    fn check_real(&self, vr: u32, v: f64) -> Result<()>;
    /// Applies a value already checked by [`Model::check_real`].
    fn set_real(&mut self, vr: u32, v: f64) -> Result<()>;
    /// [`Model::get_real`] for several variables: one model call per `fmi2GetReal` (the
    /// default is compiled per model, so the per-variable calls inside are static).
    fn get_reals(&self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = self.get_real(vr)?;
        }
        Ok(())
    }
    /// [`Model::get_reals`] for a read that needs no check of its own: true, with the values
    /// in `out`, when every `vrs` is a Real output and every output is finite now; false, with
    /// `out` untouched, otherwise (the instance then reads through its checked path). The
    /// default never takes this path.
    fn get_finite_outputs(&self, _vrs: &[u32], _out: &mut [f64]) -> bool {
        false
    }
    /// [`Model::check_real`] for several values; on a refusal, the index of the value with the
    /// error.
    fn check_reals(&self, vrs: &[u32], vals: &[f64]) -> std::result::Result<(), (usize, Error)> {
        for (i, (&vr, &v)) in vrs.iter().zip(vals).enumerate() {
            self.check_real(vr, v).map_err(|e| (i, e))?;
        }
        Ok(())
    }
    /// [`Model::set_real`] for several values already checked by [`Model::check_reals`].
    fn set_reals(&mut self, vrs: &[u32], vals: &[f64]) -> Result<()> {
        for (&vr, &v) in vrs.iter().zip(vals) {
            self.set_real(vr, v)?;
        }
        Ok(())
    }
    /// `fmi2SetReal` of Real *inputs* only, values already checked finite: an input accepts
    /// every finite value, so there is nothing more to check. True when every `vrs` is a Real
    /// input, all then set (the same effect as [`Model::set_reals`]); false, with nothing
    /// changed, when one is not (the instance then takes its checked path, which names it). The
    /// default is for a model without inputs.
    fn set_inputs(&mut self, vrs: &[u32], _vals: &[f64]) -> bool {
        vrs.is_empty()
    }
    /// Value of an Integer variable.
    fn get_integer(&self, vr: u32) -> Result<i32> {
        Err(Error::Fmi(format!(
            "value reference {vr} is not an Integer variable"
        )))
    }
    fn check_integer(&self, vr: u32, _v: i32) -> Result<()> {
        Err(Error::Fmi(format!(
            "value reference {vr} is not an Integer variable"
        )))
    }
    fn set_integer(&mut self, vr: u32, v: i32) -> Result<()> {
        self.check_integer(vr, v)
    }
    /// `fmi2SetRealInputDerivatives` for one input.
    fn set_input_derivative(&mut self, vr: u32, order: i32, v: f64) -> Result<()>;
    /// [`Model::set_input_derivative`] for several, values already checked finite; one model
    /// call per `fmi2SetRealInputDerivatives`. True when every `vrs` is a Real input and every
    /// order 1 or 2, all then set; false, with nothing changed, otherwise (as
    /// [`Model::set_inputs`]). The default is for a model without inputs.
    fn set_input_derivatives(&mut self, vrs: &[u32], _orders: &[i32], _vals: &[f64]) -> bool {
        vrs.is_empty()
    }
    /// `fmi2GetRealOutputDerivatives` for one output at the current communication point.
    fn output_derivative(&self, vr: u32, order: i32) -> Result<f64>;
    /// Advances the model from its time t by h (> 0); its time is then t + h.
    fn do_step(&mut self, h: f64) -> Result<()>;
    /// `providesDirectionalDerivative`.
    fn provides_directional_derivative(&self) -> bool {
        false
    }
    /// `fmi2GetDirectionalDerivative` (`unknowns` outputs, `knowns` inputs): `dv_unknown = J
    /// dv_known` after a step the step response, before any step the direct feedthrough (the
    /// convention of [`crate::adapter`]).
    fn directional_derivative(
        &mut self,
        _unknowns: &[u32],
        _knowns: &[u32],
        _dv_known: &[f64],
        _dv_unknown: &mut [f64],
    ) -> Result<()> {
        Err(Error::Fmi(
            "this model provides no directional derivatives (providesDirectionalDerivative = false)"
                .into(),
        ))
    }
    /// Checks what can only be checked once every parameter is set (rules between parameters);
    /// called when initialization mode ends.
    fn ready(&self) -> Result<()> {
        Ok(())
    }
    /// Moves the model's messages about the last step into `out` (none by default).
    fn drain_log(&mut self, _out: &mut Vec<crate::adapter::LogLine>) {}
    /// The first Real output that is not finite, with its value (None when all are finite).
    fn nonfinite_output(&self) -> Option<(&'static str, f64)> {
        first_nonfinite_output(self)
    }
    /// Everything needed to continue bit-identically.
    fn snapshot(&self) -> ModelSnapshot;
    /// [`Model::snapshot`] into `s`, reusing its memory.
    fn snapshot_into(&self, s: &mut ModelSnapshot) {
        *s = self.snapshot();
    }
    /// Restores a snapshot taken by the same kind of model (checked for consistency).
    fn restore(&mut self, s: &ModelSnapshot) -> Result<()>;
    /// Back to the defaults of a fresh instance.
    fn reset(&mut self);
}

/// The first Real output of `m`'s table whose value is not finite (or cannot be read).
pub fn first_nonfinite_output<M: Model + ?Sized>(m: &M) -> Option<(&'static str, f64)> {
    use crate::variables::{Causality, VarType};
    m.table()
        .vars()
        .iter()
        .filter(|v| v.causality == Causality::Output && v.ty == VarType::Real)
        .find_map(|v| match m.get_real(v.vr) {
            Ok(x) if x.is_finite() => None,
            Ok(x) => Some((v.name, x)),
            Err(_) => Some((v.name, f64::NAN)),
        })
}

/// The order given to `fmi2GetRealOutputDerivatives` must be 1 or 2 (`maxOutputDerivativeOrder`).
pub fn check_order(order: i32) -> Result<()> {
    if order == 1 || order == 2 {
        Ok(())
    } else {
        Err(Error::Fmi(format!(
            "derivative order {order} not supported (1 or 2; maxOutputDerivativeOrder = 2)"
        )))
    }
}

/// Error for a value reference that does not exist in the model.
#[cold]
pub fn unknown_vr(vr: u32) -> Error {
    Error::Fmi(format!("unknown value reference {vr}"))
}

/// Error for a value reference that is not a Real input of the model.
#[cold]
pub fn not_input(vr: u32) -> Error {
    Error::Fmi(format!("value reference {vr} is not a Real input"))
}

/// Reads `n` reals from `r` at `*pos` (snapshot unpacking).
pub fn take<'a>(r: &'a [f64], pos: &mut usize, n: usize) -> Result<&'a [f64]> {
    if *pos + n > r.len() {
        return Err(Error::Fmi("FMU state too short for this model".into()));
    }
    let s = &r[*pos..*pos + n];
    *pos += n;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_polynomial_advances_and_resets() {
        let mut p = InputPoly::new(1.0);
        p.set_derivative(1, 2.0).unwrap();
        p.set_derivative(2, 4.0).unwrap();
        assert_eq!(p.at(0.5), 1.0 + 1.0 + 0.5);
        p.advance(0.5);
        assert_eq!(p.value, 2.5);
        assert_eq!(p.d1(), Some(4.0));
        assert_eq!(p.d2(), Some(4.0));
        assert!(!p.fresh);
        // A value at a later communication point resets derivatives from an earlier one ...
        p.set(7.0);
        assert_eq!(p, InputPoly::new(7.0));
        // ... but not those set at the current point, whatever the order of the calls.
        p.set_derivative(1, 3.0).unwrap();
        p.set(8.0);
        assert_eq!((p.value, p.d1()), (8.0, Some(3.0)));
        assert!(p.set_derivative(3, 1.0).is_err());
        let mut v = Vec::new();
        p.pack(&mut v);
        assert_eq!(InputPoly::unpack(&v).unwrap(), p);
    }
}
