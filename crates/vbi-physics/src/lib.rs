//! # vbi-physics
//!
//! The physics of vehicle–bridge interaction, with no FMI and no I/O in it: the modal bridge, the
//! sprung-mass vehicle, the moving force, a finite-element beam alternative, their monolithic
//! coupling (the seed's eq. 6 generalised to N modes) and closed-form references.
//!
//! Principal types: [`ModalBridge`] (with [`BridgeParams`]) and its exact [`ModalStepper`] under
//! any number of moving contacts ([`ContactPath`]); [`VehicleParams`] and [`VehicleStepper`],
//! and for a vehicle with a wheel on a unilateral contact [`WheelStepper`] ([`WheelState`]),
//! exact between lift-offs and touch-downs; [`MovingForce`] and [`Motion`]; the FE beam [`FeBeam`] and its eigenmode form [`FeModes`];
//! [`BridgeDynamics`] ([`ModalDynamics`], [`FeDynamics`] as [`AnyDynamics`]), the bridge as a
//! stepped dynamical system for an FMU; the monolithic problems [`CoupledSystem`] and
//! [`FeCoupledSystem`] with a list of contacts ([`coupled::Contact`]: moving forces and sprung
//! masses, with or without a wheel, contact j at x0 + v t − d_j; each wheel's lift-off is an event
//! of the problem), solved by `vbi-solvers`, which knows nothing of bridges; trains of axle loads
//! [`Train`] (with the built-in HSLM-A1…A10; one vehicle per axle by [`axles`]) and their exact
//! moving-force passages [`ExactPassage`] (peaks of deflection and acceleration for the sweeps);
//! the 10-DOF [`RailCarParams`] with its exact stepper [`RailCarStepper`] (Van Loan's matrix
//! exponential, lift-off located inside a step) and trains of RailCars on either bridge
//! [`RailCarSystem`] (on a [`Beam`]), integrated with lift-off and touch-down as events by
//! [`switching`], and for the sweeps [`RailCarPassage`] (fixed-step Newmark with each car condensed
//! onto its contacts). Every sub-step loop is bounded before it starts ([`sdof::bounded_substeps`]).

// Numerical kernels index several arrays in lock-step; range loops read best there.
#![allow(clippy::needless_range_loop)]

pub mod axles;
mod bordered;
pub mod bridge;
pub mod closed_form;
pub mod contact;
pub mod coupled;
pub mod dynamics;
pub mod fe_beam;
pub mod fe_coupled;
pub mod fe_modal;
pub mod modal_step;
pub mod moving_force;
pub mod passage;
pub mod passage_ode;
pub mod railcar;
pub mod railcar_coupled;
pub mod railcar_passage;
pub mod railcar_step;
pub mod sdof;
pub mod switching;
pub mod train;
pub mod vehicle;
pub mod wheel;

pub use bridge::{BridgeParams, ModalBridge, PointLoad, MAX_MODES};
pub use contact::ContactPath;
pub use coupled::{CoupledSystem, LoadModel, Outputs};
pub use dynamics::{bridge_dynamics, AnyDynamics, BridgeDynamics, FeDynamics, ModalDynamics};
pub use fe_beam::{FeBeam, FeDamping, FeOptions};
pub use fe_coupled::FeCoupledSystem;
pub use fe_modal::{FeModalStepper, FeModes};
pub use modal_step::ModalStepper;
pub use moving_force::{Motion, MovingForce};
pub use passage::{ExactPassage, PassageOptions, PassagePeaks, PassageWork};
pub use railcar::RailCarParams;
pub use railcar_coupled::{Beam, RailCarSystem};
pub use railcar_passage::{RailCarPassage, RailCarPassageOptions, RailCarPeaks, RailCarWork};
pub use railcar_step::RailCarStepper;
pub use train::{Axle, Train};
pub use vehicle::{VehicleParams, VehicleStepper};
pub use wheel::{WheelState, WheelStepper};
