//! The uniform output time grid every integrator and the master sample on.

use crate::error::{Error, Result};

/// A uniform output grid t_i = t0 + i·dt, i = 0..=n, ending at `t_end`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub t0: f64,
    pub dt: f64,
    pub n: usize,
}

impl Grid {
    /// A grid from `t0` to `t_end` with spacing close to `dt` (the last point is exactly `t_end`).
    pub fn new(t0: f64, t_end: f64, dt: f64) -> Result<Self> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::param(
                "dt",
                format!("must be a finite number > 0, got {dt}"),
            ));
        }
        if !(t_end.is_finite() && t_end > t0) {
            return Err(Error::param(
                "t-end",
                format!("must be finite and > {t0}, got {t_end}"),
            ));
        }
        let n = ((t_end - t0) / dt - 1e-9).ceil().max(1.0) as usize;
        if n > 50_000_000 {
            return Err(Error::param(
                "dt",
                format!("gives {n} output points; use a larger step"),
            ));
        }
        Ok(Grid {
            t0,
            dt: (t_end - t0) / n as f64,
            n,
        })
    }
    /// The i-th output time.
    pub fn t(&self, i: usize) -> f64 {
        if i == self.n {
            self.t0 + self.dt * self.n as f64
        } else {
            self.t0 + self.dt * i as f64
        }
    }
    pub fn t_end(&self) -> f64 {
        self.t(self.n)
    }
}
