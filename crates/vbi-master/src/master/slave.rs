//! What the master needs of a co-simulation slave ([`CoSimSlave`]), for FMU instances and boxes.

use crate::importer::{Causality, Instance};
use vbi_core::{Error, Result};

/// A co-simulation slave as the master sees it.
pub trait CoSimSlave {
    /// Instance name (for messages).
    fn name(&self) -> &str;
    /// Value reference and causality of the Real variable `var`.
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)>;
    /// `canInterpolateInputs`.
    fn can_interpolate_inputs(&self) -> bool;
    /// `maxOutputDerivativeOrder`.
    fn max_output_derivative_order(&self) -> u32;
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()>;
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()>;
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()>;
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()>;
    fn do_step(&mut self, t: f64, h: f64) -> Result<()>;
    /// Value references of the inputs that output `vr` depends on directly (ModelStructure);
    /// `None` when unknown (then it may depend on every input).
    fn output_dependencies(&self, _vr: u32) -> Option<Vec<u32>> {
        None
    }
}

impl CoSimSlave for Instance {
    fn name(&self) -> &str {
        Instance::name(self)
    }
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)> {
        let v = self.variable(var)?;
        if v.ty.name() != "Real" {
            return Err(Error::Fmi(format!(
                "`{}.{var}` is {}, only Real variables can be connected",
                Instance::name(self),
                v.ty.name()
            )));
        }
        Ok((v.value_reference, v.causality))
    }
    fn can_interpolate_inputs(&self) -> bool {
        self.description().co_simulation.can_interpolate_inputs
    }
    fn max_output_derivative_order(&self) -> u32 {
        self.description().co_simulation.max_output_derivative_order
    }
    #[inline]
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        Instance::set_real(self, vrs, values)
    }
    #[inline]
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        Instance::get_real(self, vrs, values)
    }
    #[inline]
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()> {
        Instance::set_real_input_derivatives(self, vrs, orders, values)
    }
    #[inline]
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()> {
        Instance::get_real_output_derivatives(self, vrs, orders, values)
    }
    #[inline]
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        Instance::do_step(self, t, h)
    }
    fn output_dependencies(&self, vr: u32) -> Option<Vec<u32>> {
        self.description()
            .output_dependencies
            .get(&vr)
            .cloned()
            .flatten()
    }
}

impl<T: CoSimSlave + ?Sized> CoSimSlave for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn real_variable(&self, var: &str) -> Result<(u32, Causality)> {
        (**self).real_variable(var)
    }
    fn can_interpolate_inputs(&self) -> bool {
        (**self).can_interpolate_inputs()
    }
    fn max_output_derivative_order(&self) -> u32 {
        (**self).max_output_derivative_order()
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        (**self).set_real(vrs, values)
    }
    fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Result<()> {
        (**self).get_real(vrs, values)
    }
    fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Result<()> {
        (**self).set_real_input_derivatives(vrs, orders, values)
    }
    fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> Result<()> {
        (**self).get_real_output_derivatives(vrs, orders, values)
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<()> {
        (**self).do_step(t, h)
    }
    fn output_dependencies(&self, vr: u32) -> Option<Vec<u32>> {
        (**self).output_dependencies(vr)
    }
}
