//! Statistics of a run: macro steps taken and rejected, coupling iterations, FMI calls, the
//! largest local error estimate.

/// What a run cost and how it went (see [`super::Master::stats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Macro steps accepted, and attempts rejected by the adaptive controller.
    pub steps: usize,
    pub rejected: usize,
    /// Evaluations of the coupled step (every component stepping once) in accepted steps, and
    /// the most in one step. Explicit coupling: one per step.
    pub iterations: usize,
    pub max_iterations: usize,
    /// Evaluations in all attempts, rejected ones included.
    pub evaluations: usize,
    /// Directional derivatives asked for (one per input seed).
    pub derivatives: usize,
    /// The largest local error estimate of an accepted step, relative to its connection's scale
    /// (the largest |value| of the run, or the nominal value when larger).
    pub estimate: f64,
    /// The smallest and largest macro step taken (steps across a restart time left out).
    pub h_min: f64,
    pub h_max: f64,
    /// FMI calls and fmi2DoStep calls (as counted by the slaves).
    pub fmi_calls: u64,
    pub fmi_steps: u64,
}

impl Stats {
    /// A step of length `h` was accepted after `iters` evaluations.
    #[inline]
    pub(super) fn accept(&mut self, h: f64, iters: usize, restart: bool) {
        self.steps += 1;
        self.iterations += iters;
        self.max_iterations = self.max_iterations.max(iters);
        self.evaluations += iters;
        if !restart {
            if self.h_max == 0.0 {
                self.h_min = h;
            }
            self.h_min = self.h_min.min(h);
            self.h_max = self.h_max.max(h);
        }
    }

    /// Mean evaluations per accepted step.
    pub fn mean_iterations(&self) -> f64 {
        self.iterations as f64 / self.steps.max(1) as f64
    }
}
