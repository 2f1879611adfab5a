//! The communication points of a run: the output grid plus a point just after each restart time.

use vbi_core::Grid;

/// One macro step: from `t` to `tn`; `restart` when `tn` lies just after a restart time (no
/// interpolation across it, the history restarts there); `row` is `tn`'s output-grid row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Interval {
    pub t: f64,
    pub tn: f64,
    pub restart: bool,
    pub row: Option<usize>,
}

#[derive(Clone, Debug)]
pub(super) struct Schedule {
    points: Vec<f64>,
    /// Output-grid row of each point (usize::MAX if none) and whether it is a restart point.
    row: Vec<usize>,
    restart: Vec<bool>,
    /// Index of the current point.
    next: usize,
}

impl Schedule {
    /// The points of `grid` with the restart times inside it (each moved 1e-9 relative past the
    /// event; one within snapping distance of a grid point makes that point a restart point).
    /// With `split`, a point just before each event is added as well, so that no step but the
    /// one across the event (a few ns) contains it: what iterated schemes need, whose inputs are
    /// interpolated over the whole step.
    pub fn new(grid: &Grid, restart_times: &[f64], split: bool) -> Self {
        let mut extra: Vec<(f64, bool)> = Vec::new();
        for &t in restart_times.iter().filter(|t| t.is_finite()) {
            let d = 1e-9 * (1.0 + t.abs());
            extra.push((t + d, true));
            if split {
                extra.push((t - d, false));
            }
        }
        extra.retain(|&(t, _)| t > grid.t0 && t < grid.t_end());
        extra.sort_by(|a, b| a.0.total_cmp(&b.0));
        let cap = grid.n + 1 + extra.len();
        let mut s = Schedule {
            points: Vec::with_capacity(cap),
            row: Vec::with_capacity(cap),
            restart: Vec::with_capacity(cap),
            next: 0,
        };
        let mut ri = 0;
        for i in 0..=grid.n {
            let t = grid.t(i);
            let eps = 0.5e-9 * (1.0 + t.abs());
            while ri < extra.len() && extra[ri].0 < t - eps {
                s.push(extra[ri].0, usize::MAX, extra[ri].1);
                ri += 1;
            }
            let mut restart = false;
            while ri < extra.len() && extra[ri].0 <= t + eps {
                restart |= extra[ri].1; // the grid point itself lies just after the event
                ri += 1;
            }
            s.push(t, i, restart);
        }
        s
    }

    fn push(&mut self, t: f64, row: usize, restart: bool) {
        self.points.push(t);
        self.row.push(row);
        self.restart.push(restart);
    }

    /// The first point.
    pub fn t0(&self) -> f64 {
        self.points[0]
    }

    /// The next macro step, or None at the end.
    #[inline]
    pub fn interval(&self) -> Option<Interval> {
        let k = self.next;
        let &tn = self.points.get(k + 1)?;
        Some(Interval {
            t: self.points[k],
            tn,
            restart: self.restart[k + 1],
            row: (self.row[k + 1] != usize::MAX).then_some(self.row[k + 1]),
        })
    }

    /// The current point moves to the end of the interval.
    #[inline]
    pub fn advance(&mut self) {
        self.next += 1;
    }

    /// True when no macro step is left.
    pub fn at_end(&self) -> bool {
        self.next + 1 >= self.points.len()
    }

    /// True once a step was taken and none is left.
    pub fn done(&self) -> bool {
        self.at_end() && self.next > 0
    }

    /// Number of macro steps of a full run.
    pub fn n_steps(&self) -> usize {
        self.points.len() - 1
    }

    /// Statistics of the steps taken so far (explicit coupling: one evaluation per step; the
    /// step range leaves out the steps across restart times).
    pub fn stats(&self) -> super::Stats {
        let mut s = super::Stats {
            steps: self.next,
            iterations: self.next,
            evaluations: self.next,
            max_iterations: self.next.min(1),
            ..Default::default()
        };
        for k in 0..self.next {
            if !self.restart[k + 1] {
                let h = self.points[k + 1] - self.points[k];
                s.h_min = if s.h_max == 0.0 { h } else { s.h_min.min(h) };
                s.h_max = s.h_max.max(h);
            }
        }
        s
    }

    /// The communication points.
    pub fn points(&self) -> &[f64] {
        &self.points
    }
}
