//! # vbi-master
//!
//! An FMI 2.0 Co-Simulation importer and a co-simulation master, generic over slaves: this crate
//! knows no bridge, no vehicle and no scenario.
//!
//! Principal types:
//! - [`importer::Fmu`] and [`importer::Instance`]: open any FMI 2.0 CS FMU (unzip,
//!   modelDescription, dlopen) and call it through a safe wrapper.
//! - [`master::CoSimSlave`]: what the master needs of a slave (implemented by `Instance` and by the
//!   in-process mocks of [`master::mock`]).
//! - [`master::Master`]: Jacobi / Gauss–Seidel macro steps with input extrapolation of order 0..2,
//!   restart times, recording; explicit, iterative (Aitken), IQN-ILS and interface-Jacobian
//!   coupling ([`master::Coupling`]) with rollback, adaptive macro steps, energy residuals and
//!   run statistics ([`master::Stats`]).
//! - [`master::system::SystemSpec`]: a system of components and connections (serde JSON).

// Numerical kernels index several arrays in lock-step; range loops read best there.
#![allow(clippy::needless_range_loop)]

pub mod importer;
pub mod master;

pub use vbi_core::{Error, Grid, Result};
