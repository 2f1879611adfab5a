//! Hamming's modifier of a predictor–corrector method, for the first iterate of a coupled step.
//!
//! The predictor's error changes little from one macro step to the next, so the first iterate
//! of a step is the order-p predictor plus the last converged step's correction (its converged
//! end values minus its prediction) scaled as the predictor's error, (h/h')^(p+1). A rejected
//! step gives the correction before it back; a restart forgets it. Used by the iterative
//! schemes ([`super::accel::Accelerator`]) and the interface-Jacobian scheme alike.

#[derive(Clone, Debug)]
pub(super) struct Modifier {
    /// This step's plain prediction, the last converged step's correction and length, the
    /// correction before it (while this step may still be discarded), and whether this step
    /// has replaced it.
    pred: Vec<f64>,
    corr: Vec<f64>,
    h_corr: f64,
    corr_before: Vec<f64>,
    h_before: f64,
    ended: bool,
}

impl Modifier {
    pub fn new(n: usize) -> Self {
        Modifier {
            pred: vec![0.0; n],
            corr: vec![0.0; n],
            h_corr: 0.0,
            corr_before: vec![0.0; n],
            h_before: 0.0,
            ended: false,
        }
    }

    /// A new macro step begins: it has not replaced the correction yet.
    pub fn begin(&mut self) {
        self.ended = false;
    }

    /// Records `x` as the plain prediction of a step of length `h` (order `p`) and, with
    /// `apply`, adds the last converged step's correction scaled by (h/h')^(p+1).
    pub fn predict(&mut self, x: &mut [f64], h: f64, p: usize, apply: bool) {
        self.pred.copy_from_slice(x);
        if apply && self.h_corr > 0.0 {
            let f = (h / self.h_corr).powi(p as i32 + 1);
            for (xi, c) in x.iter_mut().zip(&self.corr) {
                *xi += f * c;
            }
        }
    }

    /// The step of length `h` converged on the end values `converged(i)`.
    pub fn end_step(&mut self, converged: impl Fn(usize) -> f64, h: f64) {
        std::mem::swap(&mut self.corr, &mut self.corr_before);
        self.h_before = self.h_corr;
        for (i, c) in self.corr.iter_mut().enumerate() {
            *c = converged(i) - self.pred[i];
        }
        self.h_corr = h;
        self.ended = true;
    }

    /// The current step was discarded (a rejected adaptive step): the correction before it
    /// comes back.
    pub fn discard(&mut self) {
        if self.ended {
            std::mem::swap(&mut self.corr, &mut self.corr_before);
            self.h_corr = self.h_before;
            self.ended = false;
        }
    }

    /// A restart: the correction is forgotten.
    pub fn clear(&mut self) {
        self.h_corr = 0.0;
    }
}
