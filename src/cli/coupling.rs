//! The coupling flags of `vbi cosim` (scheme, tolerance, iterations, adaptive step, energy
//! correction), their check and translation into [`MasterOptions`], and the per-run coupling
//! summary (steps, iterations, FMU calls, wall time, estimated and true error, energy).

use clap::{Args, ValueEnum};

use super::cosim::{pct, AlgorithmArg};
use crate::cosim::{interface_of, Comparison, CosimResult};
use crate::error::{Error, Result};
use crate::master::system::SystemSpec;
use crate::master::{AdaptiveOptions, Coupling, MasterOptions, Relaxation};
use crate::scenario::Scenario;
use crate::simulate::VehicleKind;

/// Coupling scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CouplingArg {
    /// Each FMU steps once per macro step from extrapolated inputs (the default).
    Explicit,
    /// Fixed-point iteration on the step's end values with rollback (fmi2Get/SetFMUstate),
    /// Aitken or constant relaxation.
    Iterative,
    /// Interface quasi-Newton with a least-squares Jacobian (IQN-ILS), reusing past steps.
    IqnIls,
    /// Interface Jacobians from the FMUs' step-response sensitivities
    /// (fmi2GetDirectionalDerivative, chained over the order with gauss-seidel, its default):
    /// one linear solve per step, secant-corrected, quasi-Newton where not linear.
    Jacobian,
}

impl From<CouplingArg> for Coupling {
    fn from(c: CouplingArg) -> Self {
        match c {
            CouplingArg::Explicit => Coupling::Explicit,
            CouplingArg::Iterative => Coupling::Iterative,
            CouplingArg::IqnIls => Coupling::IqnIls,
            CouplingArg::Jacobian => Coupling::Jacobian,
        }
    }
}

/// Relaxation of `--coupling iterative`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RelaxationArg {
    /// Aitken's dynamic relaxation (for Gauss-Seidel; use iqn-ils with Jacobi).
    Aitken,
    /// A constant factor --omega.
    Constant,
}

/// Default tolerance of the coupling iterations, relative to each connection's scale.
pub const ITERATION_TOL: f64 = 1e-6;
/// Default tolerance of the adaptive step's local error estimate.
pub const ADAPTIVE_TOL: f64 = 1e-4;

/// The coupling flags.
#[derive(Args, Debug, Clone)]
pub struct CouplingArgs {
    /// Coupling scheme.
    #[arg(long, value_enum, default_value_t = CouplingArg::Explicit)]
    pub coupling: CouplingArg,
    /// Tolerance, relative to each connection's scale: of the coupling iterations (default 1e-6),
    /// or with --adaptive of the local error estimate (default 1e-4; the iterations then converge
    /// to a tenth of it, inside the step's error as an implicit ODE solver's Newton iteration).
    #[arg(long, value_name = "TOL", allow_negative_numbers = true)]
    pub tol: Option<f64>,
    /// Most evaluations of a macro step by the iterative schemes (default 50); a step that has
    /// not converged then is an error (with --adaptive: a rejected step).
    #[arg(long, value_name = "N", value_parser = super::count_parser, allow_negative_numbers = true)]
    pub max_iter: Option<usize>,
    /// Adaptive macro step: a PI controller on the local error estimate, rejected steps rolled
    /// back; --macro-step is the first step. Rows are written at every accepted step.
    #[arg(long)]
    pub adaptive: bool,
    /// Smallest adaptive step in s (default: --macro-step / 2^20).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub min_step: Option<f64>,
    /// Largest adaptive step in s (default: 64 --macro-step).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub max_step: Option<f64>,
    /// Relaxation of --coupling iterative (default aitken).
    #[arg(long, value_enum)]
    pub relaxation: Option<RelaxationArg>,
    /// Relaxation factor: the constant one, or Aitken's first (defaults 1 and 0.5).
    #[arg(long, allow_negative_numbers = true)]
    pub omega: Option<f64>,
    /// IQN-ILS: past macro steps whose iterations are reused (default 8).
    #[arg(long, value_name = "Q")]
    pub reuse: Option<usize>,
    /// Feed the energy residual of each contact back into its force (NEPCE; explicit coupling).
    #[arg(long)]
    pub nepce: bool,
}

impl CouplingArgs {
    /// The extrapolation / interpolation order when --extrapolation is not given: 0 (hold) for
    /// explicit coupling, 2 for the iterated schemes (a held end value is implicit Euler's
    /// first order, and with a stiff contact it lets the wheel bounce).
    pub fn default_order(&self) -> usize {
        match self.coupling {
            CouplingArg::Explicit => 0,
            _ => 2,
        }
    }

    /// The algorithm when --algorithm is not given: Gauss–Seidel for the Jacobian scheme (one
    /// correction with the chained sensitivities and the secant pairs, after a first sweep that
    /// off the span is already within tolerance), Jacobi for the others.
    pub fn default_algorithm(&self) -> AlgorithmArg {
        match self.coupling {
            CouplingArg::Jacobian => AlgorithmArg::GaussSeidel,
            _ => AlgorithmArg::Jacobi,
        }
    }

    /// Flags that do not apply to the chosen scheme are errors, not silently ignored.
    fn check(&self) -> Result<()> {
        let c = self.coupling;
        let iterative = c != CouplingArg::Explicit;
        let only = |flag: &str, given: bool, ok: bool, what: &str| match given && !ok {
            true => Err(Error::param(flag, format!("applies to {what} only"))),
            false => Ok(()),
        };
        only(
            "--tol",
            self.tol.is_some(),
            iterative || self.adaptive,
            "--coupling iterative, iqn-ils, jacobian or --adaptive",
        )?;
        only(
            "--max-iter",
            self.max_iter.is_some(),
            iterative,
            "--coupling iterative, iqn-ils or jacobian",
        )?;
        only(
            "--relaxation",
            self.relaxation.is_some(),
            c == CouplingArg::Iterative,
            "--coupling iterative",
        )?;
        only(
            "--omega",
            self.omega.is_some(),
            c == CouplingArg::Iterative,
            "--coupling iterative",
        )?;
        only(
            "--reuse",
            self.reuse.is_some(),
            c == CouplingArg::IqnIls,
            "--coupling iqn-ils",
        )?;
        only(
            "--min-step",
            self.min_step.is_some(),
            self.adaptive,
            "--adaptive",
        )?;
        only(
            "--max-step",
            self.max_step.is_some(),
            self.adaptive,
            "--adaptive",
        )?;
        only(
            "--nepce",
            self.nepce,
            c == CouplingArg::Explicit,
            "--coupling explicit",
        )?;
        if let Some(t) = self.tol {
            if !(t.is_finite() && t > 0.0 && t < 1.0) {
                return Err(Error::param("--tol", format!("must be in (0, 1), got {t}")));
            }
        }
        if self.reuse.is_some_and(|q| q > 100) {
            return Err(Error::param("--reuse", "must be at most 100"));
        }
        Ok(())
    }

    /// Puts the scheme into `opts` for `spec` (its power bonds and, with the scenario `sc` of
    /// its monolithic counterpart, its connections' nominal magnitudes); `h0` is the macro step.
    /// With `diagnostics_off` (--no-compare) a fixed-step run (any scheme) tracks neither its
    /// error estimate nor the energy residual (NEPCE excepted).
    pub fn apply(
        &self,
        opts: &mut MasterOptions,
        spec: &SystemSpec,
        sc: Option<&Scenario>,
        kind: VehicleKind,
        h0: f64,
        diagnostics_off: bool,
    ) -> Result<()> {
        self.check()?;
        opts.coupling = self.coupling.into();
        let it = &mut opts.iteration;
        it.rtol = match self.adaptive {
            false => self.tol.unwrap_or(ITERATION_TOL),
            true => 0.1 * self.tol.unwrap_or(ADAPTIVE_TOL),
        };
        it.max_iter = self.max_iter.unwrap_or(it.max_iter);
        it.relaxation = match self.relaxation.unwrap_or(RelaxationArg::Aitken) {
            RelaxationArg::Aitken => Relaxation::Aitken(self.omega.unwrap_or(0.5)),
            RelaxationArg::Constant => Relaxation::Constant(self.omega.unwrap_or(1.0)),
        };
        it.reuse = self.reuse.unwrap_or(it.reuse);
        let (bonds, nominal) = interface_of(spec, sc, kind);
        it.nominal = nominal;
        // A fixed-step run tracks its estimate and energy unless it is only timed
        // (--no-compare): then it costs what a plain master does (adaptive steps need the
        // estimate).
        let track = !diagnostics_off || self.adaptive;
        if track || self.nepce {
            opts.power_bonds = bonds;
        }
        opts.estimate = track;
        opts.nepce = self.nepce;
        if self.adaptive {
            let mut a = AdaptiveOptions::new(self.tol.unwrap_or(ADAPTIVE_TOL), h0);
            a.h_min = self.min_step.unwrap_or(a.h_min);
            a.h_max = self.max_step.unwrap_or(a.h_max);
            opts.adaptive = Some(a);
        }
        Ok(())
    }
}

/// One line naming the scheme and its parameters.
pub fn describe(opts: &MasterOptions) -> String {
    let it = &opts.iteration;
    let scheme = match opts.coupling {
        Coupling::Explicit => "explicit".to_string(),
        Coupling::Iterative => {
            let r = match it.relaxation {
                Relaxation::Aitken(w) => format!("Aitken relaxation from {w}"),
                Relaxation::Constant(w) => format!("constant relaxation {w}"),
            };
            format!(
                "iterative ({r}, tolerance {:e}, at most {} iterations)",
                it.rtol, it.max_iter
            )
        }
        Coupling::IqnIls => format!(
            "iqn-ils (reuse {} steps, tolerance {:e}, at most {} iterations)",
            it.reuse, it.rtol, it.max_iter
        ),
        Coupling::Jacobian => format!(
            "jacobian (tolerance {:e}, at most {} iterations)",
            it.rtol, it.max_iter
        ),
    };
    match &opts.adaptive {
        None => scheme,
        Some(a) => format!(
            "{scheme}, adaptive step (tolerance {:e}, {:e} .. {:e} s)",
            a.tol, a.h_min, a.h_max
        ),
    }
}

/// The per-run summary: steps, iterations, FMU calls, wall time, estimated error, energy.
pub fn print_summary(res: &CosimResult, opts: &MasterOptions) {
    let s = &res.stats;
    println!("  coupling: {}", describe(opts));
    let steps = match opts.adaptive {
        Some(_) => format!(
            "{} macro steps ({} rejected), H {} .. {} s",
            s.steps,
            s.rejected,
            crate::cosim::short(s.h_min),
            crate::cosim::short(s.h_max)
        ),
        None => format!("{} macro steps", s.steps),
    };
    println!(
        "  {steps}; iterations per step: mean {:.2}, max {}; FMU calls {} (fmi2DoStep {}{}); wall time {:.1} ms",
        s.mean_iterations(),
        s.max_iterations,
        s.fmi_calls,
        s.fmi_steps,
        match s.derivatives {
            0 => String::new(),
            n => format!(", directional derivatives {n}"),
        },
        res.loop_seconds * 1e3
    );
    match s.estimate.is_nan() {
        true => println!("  estimated error and energy residual not tracked (--no-compare)"),
        false => println!(
            "  estimated error {:.3e} (largest local interface defect over its connection's scale)",
            s.estimate
        ),
    }
    for (name, e) in &res.energy {
        println!(
            "  energy residual {name}: {:.3e} J of {:.3e} J transferred ({})",
            e.residual,
            e.transferred,
            ratio(e.residual / e.transferred)
        );
    }
}

fn ratio(r: f64) -> String {
    if r.is_finite() {
        format!("{r:.2e}")
    } else {
        "n/a".into()
    }
}

/// The true error next to the estimate, and the peaks of w_mid and of the contact force against
/// the monolithic ones.
pub fn print_true_error(c: &Comparison, estimate: f64) {
    println!(
        "    true error {:.3e} (w_mid, u over their peaks), estimated {:.3e}",
        c.rel(),
        estimate
    );
    let peak = |name: &str, unit: &str, scale: f64, co: f64, mono: f64| {
        println!(
            "    peak {name} {:.6} {unit} against {:.6} {unit} monolithic ({} %)",
            co * scale,
            mono * scale,
            pct((co - mono) / mono)
        );
    };
    peak("w_mid", "mm", 1e3, c.cosim_peak_w_mid, c.peak_w_mid);
    if c.err_f.is_finite() && c.peak_f > 0.0 {
        println!(
            "    max |F error|     = {:.3e} N ({} % of peak {:.1} N)",
            c.err_f,
            pct(c.err_f / c.peak_f),
            c.peak_f
        );
        peak("contact force", "kN", 1e-3, c.cosim_peak_f, c.peak_f);
    }
}
