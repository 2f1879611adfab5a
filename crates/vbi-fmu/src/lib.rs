//! # vbi-fmu
//!
//! FMI 2.0 Co-Simulation export: the C ABI (`export.rs` is the only `extern "C"` module), the
//! state machine, variable tables, modelDescription generation and the FMU models over
//! `vbi-physics`. Built as the cdylib `libvbi_fmu.so` that every FMU of vbi-cosim carries.
//!
//! One library serves the four models: `fmi2Instantiate` picks the Bridge (one GUID per contact
//! count, [`instance::bridge_guid`]), the Vehicle, the MovingForce or the RailCar by `fmuGUID`
//! ([`BRIDGE_GUID`], [`VEHICLE_GUID`], [`MOVING_FORCE_GUID`], [`RAILCAR_GUID`]) and refuses any
//! other GUID. Layers, from C inward:
//! - [`export`]: pointers → slices, panic boundary, `Result` → `fmi2Status`; handles checked
//!   against the registry of live instances and FMU states ([`handles`]).
//! - [`instance::Instance`]: state machine ([`state_machine`]), variable checks against the table
//!   ([`variables`]), logging through the importer's callback, FMU states ([`fmustate`]).
//! - [`model::Model`], implemented once by [`adapter::TableModel`] from a variable table and a
//!   [`adapter::Glue`]: the models [`bridge`], [`vehicle`], [`moving_force`], [`railcar`] are
//!   each a table plus glue over [`vbi_physics`], which knows nothing of FMI.
//! - [`xml`]: modelDescription.xml generated from the tables.

// Numerical kernels index several arrays in lock-step; range loops read best there.
#![allow(clippy::needless_range_loop)]

pub mod adapter;
pub mod bridge;
pub mod export;
#[cfg(test)]
mod fe_bridge;
pub mod fmustate;
pub mod handles;
pub mod instance;
pub mod model;
pub mod moving_force;
pub mod railcar;
pub mod state_machine;
pub mod types;
pub mod variables;
pub mod vehicle;
pub mod xml;

pub use instance::{ModelKind, BRIDGE_GUID, MOVING_FORCE_GUID, RAILCAR_GUID, VEHICLE_GUID};
