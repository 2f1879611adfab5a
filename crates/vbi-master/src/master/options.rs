//! The master's options: algorithm, coupling scheme, iteration, adaptive step and energy, each
//! checked once with an error that names the field.

use super::topology::Port;
use super::CoSimSlave;
use vbi_core::{Error, Result};

/// Coupling algorithm: the order in which the components step within a macro step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Algorithm {
    /// All components step in parallel from the values at t_k.
    Jacobi,
    /// Components step one after another; later ones use the earlier ones' new values.
    GaussSeidel,
}

impl Algorithm {
    pub fn name(&self) -> &'static str {
        match self {
            Algorithm::Jacobi => "jacobi",
            Algorithm::GaussSeidel => "gauss-seidel",
        }
    }
}

/// How the inputs of a macro step are found (see the module docs of [`super`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Coupling {
    /// Each component steps once, from inputs extrapolated from the past (or, Gauss–Seidel,
    /// interpolated through the new values of the components that stepped before it).
    #[default]
    Explicit,
    /// Fixed-point iteration on the end values of the step with rollback, inputs interpolated
    /// through them (order p), constant or Aitken relaxation.
    Iterative,
    /// As `Iterative`, the end values updated by interface quasi-Newton with a least-squares
    /// Jacobian (IQN-ILS) reusing the last steps' iterations.
    IqnIls,
    /// Interface Jacobians from the slaves' step-response sensitivities
    /// (fmi2GetDirectionalDerivative, chained over the stepping order under Gauss–Seidel): the
    /// linear interface problem on the end values of the step solved after a first sweep that
    /// is not within tolerance, corrected by secant pairs (quasi-Newton) where the
    /// sensitivities are not exact or the slaves not linear; inputs interpolated (order p)
    /// through the end values, as in the iterative schemes.
    Jacobian,
}

impl Coupling {
    pub fn name(&self) -> &'static str {
        match self {
            Coupling::Explicit => "explicit",
            Coupling::Iterative => "iterative",
            Coupling::IqnIls => "iqn-ils",
            Coupling::Jacobian => "jacobian",
        }
    }
    /// True when the scheme restores the slaves' states within a step.
    pub fn rolls_back(&self) -> bool {
        *self != Coupling::Explicit
    }
}

/// Relaxation of the fixed-point iteration (`Coupling::Iterative`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Relaxation {
    /// x⁺ = x + ω r with a constant ω (1 = plain fixed point).
    Constant(f64),
    /// Aitken's dynamic relaxation, starting each step from the given ω. One scalar ω fits a
    /// Gauss–Seidel iteration (preCICE's serial coupling); under Jacobi the iteration's
    /// eigenvalues come in ± pairs that no single ω can damp once the coupling is stiff: use
    /// IQN-ILS there.
    Aitken(f64),
}

/// Convergence and update parameters of the coupling iterations.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationOptions {
    /// Relative tolerance: a connection has converged when |H(x) − x| ≤ atol + rtol · scale.
    pub rtol: f64,
    /// Absolute tolerance per connection (link order); empty = 0 for all.
    pub atol: Vec<f64>,
    /// Nominal magnitude per connection (link order; 0 = unknown): the scale is the larger of it
    /// and the largest |value| so far. Empty = none.
    pub nominal: Vec<f64>,
    /// Evaluations of the coupled step at most (a step that has not converged then is an error,
    /// or a rejection in adaptive mode).
    pub max_iter: usize,
    pub relaxation: Relaxation,
    /// IQN-ILS: steps whose iterations are reused (q).
    pub reuse: usize,
    /// IQN-ILS: relaxation of the first iteration when no column is known.
    pub initial_relaxation: f64,
    /// IQN-ILS: QR2 filter (a column whose new part is below this fraction of its norm is dropped).
    pub filter: f64,
}

impl Default for IterationOptions {
    fn default() -> Self {
        IterationOptions {
            rtol: 1e-6,
            atol: Vec::new(),
            nominal: Vec::new(),
            max_iter: 50,
            relaxation: Relaxation::Aitken(0.5),
            reuse: 8,
            initial_relaxation: 0.1,
            filter: 1e-6,
        }
    }
}

/// Adaptive macro steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveOptions {
    /// Tolerance of the local error estimate, relative to each connection's scale.
    pub tol: f64,
    /// Smallest and largest macro step (s). The first step is the grid's.
    pub h_min: f64,
    pub h_max: f64,
    /// Safety factor of the step-size controller.
    pub safety: f64,
}

impl AdaptiveOptions {
    /// `tol` with steps from `h0 / 2²⁰` to `h0 * 64` around the first step `h0`. (The first
    /// steps, and those after a restart, extrapolate from one point: their estimate is first
    /// order and may ask for a step far below `h0` for a while.)
    pub fn new(tol: f64, h0: f64) -> Self {
        AdaptiveOptions {
            tol,
            h_min: h0 / 1048576.0,
            h_max: h0 * 64.0,
            safety: 0.8,
        }
    }
}

/// A power bond: an effort (force) connection and the flow (velocity) connection that goes back
/// the other way between the same two components (link indices). The power the effort's source
/// puts in is effort · flow received; the power its destination takes is effort received · flow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PowerBond {
    pub effort: usize,
    pub flow: usize,
}

/// Options of the master.
#[derive(Clone, Debug, PartialEq)]
pub struct MasterOptions {
    pub algorithm: Algorithm,
    /// Input extrapolation / interpolation order p ∈ {0, 1, 2}.
    pub extrapolation: usize,
    /// Use the sources' `fmi2GetRealOutputDerivatives` (up to their `maxOutputDerivativeOrder`)
    /// instead of finite differences of past values, for outputs that ModelStructure declares
    /// independent of every input (others keep the finite differences).
    pub output_derivatives: bool,
    /// Stepping / evaluation order (component indices); empty = as given.
    pub order: Vec<usize>,
    /// Passes over the components at each communication point to make direct-feedthrough outputs
    /// consistent with the new inputs.
    pub sweeps: usize,
    /// Times where inputs are not smooth (see the module docs).
    pub restart_times: Vec<f64>,
    /// The coupling scheme.
    pub coupling: Coupling,
    pub iteration: IterationOptions,
    /// Adaptive macro steps (None: the grid's fixed step).
    pub adaptive: Option<AdaptiveOptions>,
    /// Interfaces whose energy residual is accounted.
    pub power_bonds: Vec<PowerBond>,
    /// Feed each bond's energy residual back into its effort in the next step (NEPCE-style;
    /// explicit coupling only).
    pub nepce: bool,
    /// Track the local error estimate ([`super::Stats::estimate`]) on a fixed-step run, any
    /// scheme (adaptive steps and NEPCE always do: they need it). Off, the explicit path costs
    /// what a plain master's does (about 3 % of a macro step's instructions) and the iterated
    /// ones skip the estimate of every accepted step (their connections' scales are kept).
    pub estimate: bool,
}

impl Default for MasterOptions {
    fn default() -> Self {
        MasterOptions {
            algorithm: Algorithm::Jacobi,
            extrapolation: 0,
            output_derivatives: false,
            order: Vec::new(),
            sweeps: 2,
            restart_times: Vec::new(),
            coupling: Coupling::Explicit,
            iteration: IterationOptions::default(),
            adaptive: None,
            power_bonds: Vec::new(),
            nepce: false,
            estimate: false,
        }
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    if !(v.is_finite() && v > 0.0) {
        return Err(Error::param(
            field,
            format!("must be finite and > 0, got {v}"),
        ));
    }
    Ok(())
}

/// Checks the coupling, iteration, adaptive and energy options against the slaves.
pub(super) fn check<S: CoSimSlave>(
    slaves: &[S],
    opts: &MasterOptions,
    ports: &[Port],
) -> Result<()> {
    let n_links: usize = ports.iter().map(|p| p.in_vrs.len()).sum();
    let it = &opts.iteration;
    positive("tol", it.rtol)?;
    if !(1..=10_000).contains(&it.max_iter) {
        return Err(Error::param(
            "max-iter",
            format!("must be 1 ..= 10000, got {}", it.max_iter),
        ));
    }
    let (name, w) = match it.relaxation {
        Relaxation::Constant(w) => ("relaxation", w),
        Relaxation::Aitken(w) => ("relaxation", w),
    };
    if !(w > 0.0 && w <= 2.0) {
        return Err(Error::param(name, format!("ω must be in (0, 2], got {w}")));
    }
    if !(it.initial_relaxation > 0.0 && it.initial_relaxation <= 2.0) {
        return Err(Error::param(
            "initial relaxation",
            format!("must be in (0, 2], got {}", it.initial_relaxation),
        ));
    }
    if it.reuse > 100 {
        return Err(Error::param(
            "reuse",
            format!("must be <= 100, got {}", it.reuse),
        ));
    }
    if !(0.0..1.0).contains(&it.filter) {
        return Err(Error::param(
            "filter",
            format!("must be in [0, 1), got {}", it.filter),
        ));
    }
    for b in &opts.power_bonds {
        if b.effort >= n_links || b.flow >= n_links || b.effort == b.flow {
            return Err(Error::param(
                "power bond",
                format!(
                    "links {} and {} are not two of the {n_links} connections",
                    b.effort, b.flow
                ),
            ));
        }
    }
    if opts.nepce && opts.coupling != super::Coupling::Explicit {
        return Err(Error::param(
            "nepce",
            "the energy correction applies to explicit coupling only",
        ));
    }
    if opts.nepce && opts.power_bonds.is_empty() {
        return Err(Error::param("nepce", "needs at least one power bond"));
    }
    check_slaves(slaves, opts, ports)?;
    if let Some(a) = &opts.adaptive {
        positive("tol", a.tol)?;
        positive("h-min", a.h_min)?;
        positive("h-max", a.h_max)?;
        if a.h_min > a.h_max {
            return Err(Error::param("h-min", "must not exceed h-max"));
        }
        if !(a.safety > 0.0 && a.safety <= 1.0) {
            return Err(Error::param(
                "safety",
                format!("must be in (0, 1], got {}", a.safety),
            ));
        }
    }
    Ok(())
}

/// What the scheme needs of every slave: states for rollback, derivatives for the Jacobian
/// scheme, variable steps for the adaptive one.
fn check_slaves<S: CoSimSlave>(slaves: &[S], opts: &MasterOptions, ports: &[Port]) -> Result<()> {
    let scheme = match opts.adaptive {
        Some(_) => format!("{} coupling with adaptive steps", opts.coupling.name()),
        None => format!("{} coupling", opts.coupling.name()),
    };
    for (s, port) in slaves.iter().zip(ports) {
        if (opts.coupling.rolls_back() || opts.adaptive.is_some()) && !s.can_save_state() {
            return Err(Error::Fmi(format!(
                "component `{}` cannot save and restore its state (canGetAndSetFMUstate=\"false\"): {scheme} needs rollback",
                s.name()
            )));
        }
        let coupled = !port.in_vrs.is_empty() && !port.out_vrs.is_empty();
        if opts.coupling == super::Coupling::Jacobian
            && coupled
            && !s.provides_directional_derivative()
        {
            return Err(Error::Fmi(format!(
                "component `{}` provides no directional derivatives (providesDirectionalDerivative=\"false\"): {scheme} needs them",
                s.name()
            )));
        }
        if opts.adaptive.is_some() && !s.can_vary_step() {
            return Err(Error::Fmi(format!(
                "component `{}` cannot vary its communication step (canHandleVariableCommunicationStepSize=\"false\"): adaptive steps need it",
                s.name()
            )));
        }
    }
    Ok(())
}
