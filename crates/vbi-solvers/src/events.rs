//! Events: sign changes of a problem's event functions (a unilateral contact opening or closing),
//! located by bisection on the step length so that every integrator ends a step on them.
//!
//! A problem declares `n_events()` functions g_i of its state ([`crate::OdeProblem::events`],
//! [`crate::SecondOrderProblem::events`]). Where one changes sign the right-hand side has a kink
//! (a force written max(0, ·)) or the problem switches its coefficients
//! ([`crate::SecondOrderProblem::handle_event`]). An integrator that steps across such a point
//! blindly drops to first order there; instead, after each step it compares the signs with the
//! side recorded for each function ([`Tracker`]); when one has flipped it finds by bisection the
//! shortest step that flips it (to ~1e-12 of the step), takes that step, reports the [`Event`] and
//! goes on from there with the rest of the step. The step that lands is on the far side of the
//! root, so the next step starts with the new sign and the same event is not found twice.

use vbi_core::{Error, Result};

/// Event function `index` changed sign at time `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub index: usize,
    pub t: f64,
    /// From negative to positive (a contact closing); false: from positive to negative (a contact
    /// opening, e.g. a wheel lifting off).
    pub rising: bool,
}

/// Most events one integration may meet (a contact that chatters is an error, not a hang).
pub const MAX_EVENTS: usize = 100_000;

/// Bisection halvings at most (the bracket then is 2^-60 of the step).
const MAX_BISECTIONS: usize = 60;

/// Relative width of the final bracket (of the step length).
const LOCATE_RTOL: f64 = 1e-12;

/// The side of every event function, its work buffers and the event count.
pub(crate) struct Tracker {
    positive: Vec<bool>,
    /// g at the end of the latest trial.
    pub g: Vec<f64>,
    /// The state at the start of the current piece (for trials from it).
    pub start: Vec<f64>,
    /// A second state buffer (Newmark keeps u, v and a).
    pub start2: Vec<f64>,
    pub start3: Vec<f64>,
    count: usize,
}

impl Tracker {
    /// Sides from the event functions `g0` at the start (g ≥ 0 counts as positive); buffers for
    /// states of `dim` values.
    pub fn new(g0: Vec<f64>, dim: usize) -> Self {
        let positive = g0.iter().map(|g| g.is_nan() || *g >= 0.0).collect();
        let n = if g0.is_empty() { 0 } else { dim };
        Tracker {
            positive,
            g: g0,
            start: vec![0.0; n],
            start2: vec![0.0; n],
            start3: vec![0.0; n],
            count: 0,
        }
    }

    /// No event functions: integrators skip every check.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.positive.is_empty()
    }

    /// Has some function in `self.g` left its recorded side (strictly: 0 is on either side)?
    #[inline]
    pub fn flipped(&self) -> bool {
        self.g
            .iter()
            .zip(&self.positive)
            .any(|(g, p)| if *p { *g < 0.0 } else { *g > 0.0 })
    }

    /// Records the functions of `self.g` that flipped as events at `t`, reporting each.
    pub fn commit(&mut self, t: f64, on_event: &mut dyn FnMut(&Event)) -> Result<Vec<Event>> {
        let mut out = Vec::new();
        for (i, (g, p)) in self.g.iter().zip(self.positive.iter_mut()).enumerate() {
            let flip = if *p { *g < 0.0 } else { *g > 0.0 };
            if !flip {
                continue;
            }
            *p = !*p;
            self.count += 1;
            if self.count > MAX_EVENTS {
                return Err(Error::Solver(format!(
                    "more than {MAX_EVENTS} events by t = {t} (event function {i} keeps changing \
                     sign: a contact that chatters?); take shorter steps or check the model"
                )));
            }
            let ev = Event {
                index: i,
                t,
                rising: *p,
            };
            on_event(&ev);
            out.push(ev);
        }
        Ok(out)
    }
}

/// The shortest step length s in (0, h] after which `flipped(s)` holds, given that it holds for
/// s = h: bisection, returning the far end of a bracket at most 1e-12 h wide (or as narrow as the
/// floating-point times allow). `flipped` is a trial step of length s from the same start.
pub(crate) fn locate(h: f64, mut flipped: impl FnMut(f64) -> Result<bool>) -> Result<f64> {
    let (mut lo, mut hi) = (0.0, h);
    for _ in 0..MAX_BISECTIONS {
        if hi - lo <= LOCATE_RTOL * h {
            break;
        }
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if flipped(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracker_reports_each_flip_once_with_its_direction() {
        let mut t = Tracker::new(vec![1.0, -2.0, 0.0], 3);
        assert!(!t.flipped());
        t.g.copy_from_slice(&[0.5, 0.0, 1.0]);
        assert!(!t.flipped(), "0 is on either side; positive stays positive");
        t.g.copy_from_slice(&[-0.5, 1.0, 1.0]);
        assert!(t.flipped());
        let mut seen = Vec::new();
        let evs = t.commit(2.0, &mut |e| seen.push(*e)).unwrap();
        assert_eq!(evs, seen);
        assert_eq!(
            evs,
            vec![
                Event {
                    index: 0,
                    t: 2.0,
                    rising: false
                },
                Event {
                    index: 1,
                    t: 2.0,
                    rising: true
                }
            ]
        );
        assert!(!t.flipped(), "the new sides are recorded");
    }

    #[test]
    fn bisection_finds_the_root_to_the_bracket_width() {
        let root = 0.3141592653589793;
        let s = locate(1.0, |s| Ok(s >= root)).unwrap();
        assert!(s >= root && s - root <= 1e-12, "{s}");
        // A root at the very end.
        assert_eq!(locate(1.0, |s| Ok(s >= 1.0)).unwrap(), 1.0);
    }

    #[test]
    fn a_chattering_function_is_an_error() {
        let mut t = Tracker::new(vec![1.0], 1);
        let mut e = Ok(Vec::new());
        for k in 0..=MAX_EVENTS {
            t.g[0] = if k % 2 == 0 { -1.0 } else { 1.0 };
            e = t.commit(k as f64, &mut |_| ());
            if e.is_err() {
                break;
            }
        }
        assert!(e.unwrap_err().to_string().contains("chatters"));
    }
}
