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
    /// `canHandleVariableCommunicationStepSize`.
    fn can_vary_step(&self) -> bool {
        true
    }
    /// `canGetAndSetFMUstate`: [`CoSimSlave::save_state`] and [`CoSimSlave::restore_state`]
    /// work (iterative coupling and rejected adaptive steps need them).
    fn can_save_state(&self) -> bool {
        false
    }
    /// Saves the complete state (fmi2GetFMUstate) into the slave's one rollback slot.
    fn save_state(&mut self) -> Result<()> {
        Err(unsupported(self.name(), "fmi2GetFMUstate"))
    }
    /// Restores the state of the last [`CoSimSlave::save_state`] (fmi2SetFMUstate).
    fn restore_state(&mut self) -> Result<()> {
        Err(unsupported(self.name(), "fmi2SetFMUstate"))
    }
    /// `providesDirectionalDerivative`.
    fn provides_directional_derivative(&self) -> bool {
        false
    }
    /// fmi2GetDirectionalDerivative: `dv_unknown = J dv_known` with J = ∂unknowns/∂knowns. After
    /// a step this is the step response: how the outputs at its end change with each input's
    /// value held over the step (the convention of this project's FMUs).
    fn directional_derivative(
        &mut self,
        _unknowns: &[u32],
        _knowns: &[u32],
        _dv_known: &[f64],
        _dv_unknown: &mut [f64],
    ) -> Result<()> {
        Err(unsupported(self.name(), "fmi2GetDirectionalDerivative"))
    }
    /// FMI calls made so far and the fmi2DoStep calls among them (for run statistics; 0 when
    /// the slave does not count).
    fn call_counts(&self) -> (u64, u64) {
        (0, 0)
    }
}

#[cold]
fn unsupported(name: &str, call: &str) -> Error {
    Error::Fmi(format!("`{name}` does not provide {call}"))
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
    fn can_vary_step(&self) -> bool {
        (self.description().co_simulation).can_handle_variable_communication_step_size
    }
    fn can_save_state(&self) -> bool {
        self.description().co_simulation.can_get_and_set_fmu_state
    }
    fn save_state(&mut self) -> Result<()> {
        self.save_rollback()
    }
    fn restore_state(&mut self) -> Result<()> {
        self.restore_rollback()
    }
    fn provides_directional_derivative(&self) -> bool {
        (self.description().co_simulation).provides_directional_derivative
    }
    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        self.get_directional_derivative(unknowns, knowns, dv_known, dv_unknown)
    }
    fn call_counts(&self) -> (u64, u64) {
        Instance::call_counts(self)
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
    fn can_vary_step(&self) -> bool {
        (**self).can_vary_step()
    }
    fn can_save_state(&self) -> bool {
        (**self).can_save_state()
    }
    fn save_state(&mut self) -> Result<()> {
        (**self).save_state()
    }
    fn restore_state(&mut self) -> Result<()> {
        (**self).restore_state()
    }
    fn provides_directional_derivative(&self) -> bool {
        (**self).provides_directional_derivative()
    }
    fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        (**self).directional_derivative(unknowns, knowns, dv_known, dv_unknown)
    }
    fn call_counts(&self) -> (u64, u64) {
        (**self).call_counts()
    }
}
