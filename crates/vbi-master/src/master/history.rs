//! History of the exchanged values and the input polynomials predicted from it.
//!
//! The history holds, per connection, the source output at the last (up to three) accepted
//! communication points, newest first, and optionally the source's output derivatives at the
//! newest point. It changes only when a macro step is accepted ([`History::push`]), so a step
//! may be computed, discarded and computed again from the same history.

use super::inputs::InputPoly;
use super::topology::Topology;
use super::CoSimSlave;
use vbi_core::Result;

/// History depth (p + 1 for p = 2).
const HIST: usize = 3;

/// `fmi2GetRealOutputDerivatives` queries of one component and where each value goes.
#[derive(Clone, Debug, Default)]
struct DerivativeQuery {
    vrs: Vec<u32>,
    orders: Vec<i32>,
    vals: Vec<f64>,
    /// (connection, order) of each value.
    dest: Vec<(usize, usize)>,
}

/// The past of one connection.
#[derive(Clone, Copy, Debug, Default)]
struct Past {
    /// Values, newest first.
    y: [f64; HIST],
    /// Output derivatives (orders 1, 2) at the newest point, and how many are taken.
    der: [f64; 2],
    n_der: usize,
}

#[derive(Clone, Debug)]
pub(super) struct History {
    /// Extrapolation / interpolation order p.
    p: usize,
    /// Times (newest first) and the number of valid entries.
    t: [f64; HIST],
    len: usize,
    /// Per connection.
    conns: Vec<Past>,
    queries: Vec<DerivativeQuery>,
}

fn divided(y0: f64, y1: f64, t0: f64, t1: f64) -> f64 {
    (y0 - y1) / (t0 - t1)
}

impl History {
    /// An empty history of order `p` for the connections of `topo`; with `output_derivatives`,
    /// outputs that depend on no input take their derivatives from the source
    /// (up to its `maxOutputDerivativeOrder`).
    pub fn new<S: CoSimSlave>(
        slaves: &[S],
        topo: &Topology,
        p: usize,
        output_derivatives: bool,
    ) -> Self {
        let n = topo.conns.len();
        let mut h = History {
            p,
            t: [0.0; HIST],
            len: 0,
            conns: vec![Past::default(); n],
            queries: vec![DerivativeQuery::default(); slaves.len()],
        };
        if output_derivatives && p > 0 {
            for (ci, c) in topo.conns.iter().enumerate() {
                // Only outputs that depend on no input: the derivative of a direct-feedthrough
                // output needs the derivatives of its inputs, which a fresh fmi2SetReal clears.
                let vr = topo.ports[c.src].out_vrs[c.src_slot];
                let s = &slaves[c.src];
                let free = s.output_dependencies(vr).is_some_and(|d| d.is_empty());
                let m = if free {
                    (s.max_output_derivative_order() as usize).min(p)
                } else {
                    0
                };
                h.conns[ci].n_der = m;
                let q = &mut h.queries[c.src];
                for k in 1..=m {
                    q.vrs.push(vr);
                    q.orders.push(k as i32);
                    q.vals.push(0.0);
                    q.dest.push((ci, k));
                }
            }
        }
        h
    }

    /// True before the first point is pushed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Connection `ci`'s value at the newest accepted point.
    #[inline]
    pub fn newest(&self, ci: usize) -> f64 {
        self.conns[ci].y[0]
    }

    /// The local error estimate of connection `ci` over the explicit step to (`tn`, `yn`): the
    /// largest difference between the input polynomial `sent` and the values the step's ends
    /// turned out to have (the defect of the extrapolation at the end of the step; for a shifted
    /// input, the shift). Converged steps have their own estimate (`Master::converged_defect`).
    #[inline]
    pub fn defect(&self, ci: usize, sent: &InputPoly, yn: f64, tn: f64) -> f64 {
        let h = tn - self.t[0];
        (sent.value(h) - yn)
            .abs()
            .max((sent.u0 - self.conns[ci].y[0]).abs())
    }

    /// Accepts the point `t`: `values[places[ci]]` is connection ci's source output there;
    /// `track(ci, before, after)` sees each connection's newest value before and after the
    /// point (a caller's statistics in the same pass). After a restart the older values are
    /// forgotten.
    #[inline]
    pub fn push(
        &mut self,
        t: f64,
        restart: bool,
        (values, places): (&[f64], &[usize]),
        mut track: impl FnMut(usize, f64, f64),
    ) {
        if restart {
            self.len = 0;
        }
        self.t.copy_within(0..HIST - 1, 1);
        self.t[0] = t;
        self.len = (self.len + 1).min(HIST);
        let shift = self.p > 0;
        for (ci, (h, &at)) in self.conns.iter_mut().zip(places).enumerate() {
            let y = values[at];
            track(ci, h.y[0], y);
            if shift {
                h.y.copy_within(0..HIST - 1, 1);
            }
            h.y[0] = y;
        }
    }

    /// Reads the sources' output derivatives at the newest point (if any were asked for).
    pub fn fetch_output_derivatives<S: CoSimSlave>(&mut self, slaves: &mut [S]) -> Result<()> {
        for (q, s) in self.queries.iter_mut().zip(slaves) {
            if q.vrs.is_empty() {
                continue;
            }
            s.get_real_output_derivatives(&q.vrs, &q.orders, &mut q.vals)?;
            for (&(ci, order), &v) in q.dest.iter().zip(&q.vals) {
                self.conns[ci].der[order - 1] = v;
            }
        }
        Ok(())
    }

    /// Connection `ci`'s input over the next step: the polynomial through its last p + 1 values
    /// (fewer at the start and after a restart), or the source's output derivatives where those
    /// are taken.
    #[inline]
    pub fn extrapolation(&self, ci: usize) -> InputPoly {
        let (past, t) = (&self.conns[ci], &self.t);
        let (y, m) = (&past.y, past.n_der);
        let order = self.p.min(self.len.saturating_sub(1)).max(m);
        let mut d = [0.0; 2];
        match order {
            0 => {}
            1 => d[0] = divided(y[0], y[1], t[0], t[1]),
            _ => {
                let f01 = divided(y[0], y[1], t[0], t[1]);
                let f12 = divided(y[1], y[2], t[1], t[2]);
                let f012 = (f01 - f12) / (t[0] - t[2]);
                d[0] = f01 + f012 * (t[0] - t[1]);
                d[1] = 2.0 * f012;
            }
        }
        // (A loop rather than copy_from_slice: m ≤ 2, and a memcpy call per input cost more
        // than the copy.)
        for (dk, &o) in d.iter_mut().zip(&past.der).take(m) {
            *dk = o;
        }
        InputPoly { u0: y[0], d, order }
    }

    /// Connection `ci`'s input over the step to `tn` when its source has already stepped to
    /// `tn` with the new value `yn` (Gauss–Seidel): the polynomial through `yn` and the last p
    /// values; for p = 0, `yn` held.
    #[inline]
    pub fn interpolation(&self, ci: usize, yn: f64, tn: f64) -> InputPoly {
        let (y, t) = (&self.conns[ci].y, &self.t);
        let order = self.p.min(self.len);
        let mut d = [0.0; 2];
        match order {
            0 => {
                return InputPoly {
                    u0: yn,
                    d,
                    order: 0,
                }
            }
            1 => d[0] = divided(yn, y[0], tn, t[0]),
            _ => {
                let f0n = divided(yn, y[0], tn, t[0]);
                let f01 = divided(y[0], y[1], t[0], t[1]);
                let f0n1 = (f0n - f01) / (tn - t[1]);
                d[0] = f0n + f0n1 * (t[0] - tn);
                d[1] = 2.0 * f0n1;
            }
        }
        InputPoly { u0: y[0], d, order }
    }
}
