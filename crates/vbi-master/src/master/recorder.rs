//! The recorder: chosen outputs at the output-grid points, into rows preallocated for the grid.
//!
//! Every recorded value has a place in the exchange plan's buffer: an exchanged output, a
//! recorded output read with its component's last exchange read, or one read by the plan's
//! recording reads, made only at recorded points. [`Recorder::record`] writes a whole row, so a
//! macro step that is computed again (a retried step) simply records its row again.

use super::plan::ExchangePlan;
use super::topology::Recorded;
use super::CoSimSlave;
use vbi_core::Result;

#[derive(Clone, Debug)]
pub(super) struct Recorder {
    n_cols: usize,
    /// The place of each column in the exchange plan.
    places: Vec<usize>,
    rows: Vec<f64>,
    /// The time of each row.
    times: Vec<f64>,
    /// Rows written so far (the highest written row + 1).
    done: usize,
}

impl Recorder {
    /// A recorder of `recorded` for `n_rows` rows, from the places of `plan`.
    pub fn new(recorded: &[Recorded], plan: &ExchangePlan, n_comps: usize, n_rows: usize) -> Self {
        // The recorded-only outputs of a component are in record order from its place on.
        let mut taken = vec![0; n_comps];
        let places = recorded
            .iter()
            .map(|rec| match *rec {
                Recorded::Exchanged { comp, slot } => plan.out_place(comp, slot),
                Recorded::Other { comp, .. } => {
                    taken[comp] += 1;
                    plan.recorded_place(comp)
                        .map_or(usize::MAX, |p| p + taken[comp] - 1)
                }
            })
            .collect::<Vec<_>>();
        debug_assert!(places.iter().all(|&p| p != usize::MAX));
        Recorder {
            n_cols: recorded.len(),
            places,
            rows: vec![0.0; n_rows * recorded.len()],
            times: vec![0.0; n_rows],
            done: 0,
        }
    }

    /// Records row `row` at time `t` (just after the exchange at its point). Rows beyond those
    /// preallocated (an adaptive run that took more steps than foreseen) grow the buffers.
    /// (Always inlined: one call per macro step, whose arguments are in registers there.)
    #[inline(always)]
    pub fn record<S: CoSimSlave>(
        &mut self,
        row: usize,
        t: f64,
        slaves: &mut [S],
        plan: &mut ExchangePlan,
    ) -> Result<()> {
        plan.read_recorded(slaves)?;
        if row >= self.times.len() {
            self.grow(row + 1);
        }
        self.times[row] = t;
        let vals = plan.values();
        let dst = &mut self.rows[row * self.n_cols..(row + 1) * self.n_cols];
        for (d, &p) in dst.iter_mut().zip(&self.places) {
            *d = vals[p];
        }
        self.done = self.done.max(row + 1);
        Ok(())
    }

    #[cold]
    fn grow(&mut self, n: usize) {
        let n = n.max(2 * self.times.len());
        self.times.resize(n, 0.0);
        self.rows.resize(n * self.n_cols, 0.0);
    }

    /// The times of the rows recorded so far.
    pub fn times(&self) -> &[f64] {
        &self.times[..self.done]
    }

    /// The rows recorded so far, `n_cols` values each.
    pub fn rows(&self) -> &[f64] {
        &self.rows[..self.done * self.n_cols]
    }

    pub fn n_cols(&self) -> usize {
        self.n_cols
    }
}
