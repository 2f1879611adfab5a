//! # vbi-cosim
//!
//! Vehicle–bridge interaction dynamics as FMI 2.0 co-simulation. A railway vehicle (a visco-elastic
//! sprung mass, or a moving force) crosses a simply supported Euler–Bernoulli beam; the coupled
//! system is the seed paper's eq. 6, generalised to N modes.
//!
//! Principal types:
//! - [`physics::ModalBridge`], [`physics::VehicleParams`], [`physics::MovingForce`]: the models,
//!   knowing nothing of FMI; [`physics::CoupledSystem`] is their monolithic coupling.
//! - [`solvers`]: problem traits ([`solvers::OdeProblem`], [`solvers::SecondOrderProblem`]) and
//!   steppers (RK4, Dormand–Prince 5(4), Newmark-β), knowing nothing of bridges.
//! - [`scenario::Scenario`]: a case (serde JSON), defaulting to the seed's Table 1.
//! - [`simulate::simulate`]: a monolithic reference run with its [`simulate::Summary`].
//! - [`sweep::SweepPlan`]: trains × speeds × bridges of exact moving-force passages
//!   ([`physics::ExactPassage`]), with [`en1991`] helpers for the EN 1991-2 checks.

// Numerical kernels index several arrays in lock-step; range loops read best there.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod cli;
pub mod cosim;
pub mod demo;
pub mod en1991;
pub mod figures;
pub mod fmu_build;
pub mod plot;
pub mod railcar_case;
pub mod scenario;
pub mod simulate;
pub mod study;
pub mod sweep;
pub mod systems;

// The member crates, under the names the application (and its tests) use for them.
pub use vbi_core as error;
pub use vbi_fmu as fmi2;
pub use vbi_master::{importer, master};
pub use vbi_physics as physics;
pub use vbi_solvers as solvers;

pub use vbi_core::{Error, Result};
