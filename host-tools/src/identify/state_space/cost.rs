//! The state-space objective: the free-run error over a stage's windows
//! and its exact gradient, one task per block of windows in parallel,
//! through the plain or the AVX2 kernel (the same bits).

use super::*;

/// The windows one task runs: `(sequence, start, end)`.
pub(super) struct Windows<'a> {
    /// The encoder's weights (the tail of θ; empty without latent states).
    pub(super) enc_w: &'a [f64],
    pub(super) tasks: &'a [(usize, usize, usize)],
    pub(super) total: f64,
}

impl StateProblem {
    /// Window start indices of a sequence of length `n`: windows of the
    /// current stage's length, overlapping by half.
    fn windows(&self, n: usize) -> Vec<(usize, usize)> {
        crate::identify::window::half_overlapping(n, self.window.samples(self.dt, n))
    }

    fn tasks(&self) -> Vec<(usize, usize, usize)> {
        self.seqs
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                self.windows(s.x.len())
                    .into_iter()
                    .map(move |(a, b)| (i, a, b))
            })
            .collect()
    }

    fn total(&self, tasks: &[(usize, usize, usize)]) -> f64 {
        tasks
            .iter()
            .map(|(_, a, b)| (b - a - 1) as f64)
            .sum::<f64>()
            * self.n_meas as f64
    }

    /// Cost `½·mean(((x̂ − x)/σ_x)²)` over all windows, measured states and
    /// predicted samples.
    pub fn cost(&self, theta: &[f64]) -> f64 {
        self.cost_grad_impl(theta, false).0
    }

    /// Cost and exact gradient.
    pub fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        self.cost_grad_impl(theta, true)
    }

    fn cost_grad_impl(&self, theta: &[f64], grad: bool) -> (f64, Vec<f64>) {
        let n_model = self.n_model_params();
        let infinite = || {
            let n = if grad { theta.len() } else { 0 };
            (f64::INFINITY, vec![0.0; n])
        };
        let Some((ex, cache)) = self.dims.explicit(&theta[..n_model]) else {
            return infinite();
        };
        let tail = self.runtime_tail(&ex);
        let mut p = self.fixed.clone();
        p.extend(&tail);
        let Ok(proto) = HostStateSpace::from_flat(self.shape, self.dt, &p) else {
            return infinite();
        };
        let proto = Box::new(proto);
        let tasks = self.tasks();
        let total = self.total(&tasks);
        let n_enc = theta.len() - n_model;
        let n_grad = tail.len() + n_enc;
        // One task per window (not per sequence): balanced on any core
        // count, and deterministic (summed in a fixed order).
        let chunk = tasks.len().div_ceil(8).max(1);
        let parts: Vec<(f64, Vec<f64>)> = tasks
            .par_chunks(chunk)
            .map(|ts| {
                let mut model = proto.clone();
                let mut g = vec![0.0; if grad { n_grad } else { 0 }];
                // The thread's scratch buffers, kept from call to call (no
                // allocation and no fresh pages per evaluation); every
                // value in them is written before it is read.
                let sse = SCRATCH.with(|cell| {
                    let mut buf = cell.take();
                    let run = Windows {
                        enc_w: self.encoder_weights(theta),
                        tasks: ts,
                        total,
                    };
                    let sse =
                        self.run_windows(&run, &tail, &mut model, &mut g, &mut buf, self.wide);
                    if grad {
                        buf.flush(&mut g, self.shape.h, self.shape.nx + self.shape.nu);
                    }
                    cell.set(buf);
                    sse
                });
                (sse, g)
            })
            .collect();
        let mut g = vec![0.0; if grad { n_grad } else { 0 }];
        let mut j = 0.0;
        for (c, gs) in &parts {
            j += c;
            for (a, b) in g.iter_mut().zip(gs) {
                *a += b;
            }
        }
        let c = 0.5 * j / total;
        if !grad {
            return (c, vec![]);
        }
        let gx = self.explicit_grad(&g[..tail.len()]);
        let mut out = self.dims.pullback(&cache, &gx);
        out.extend_from_slice(&g[tail.len()..]);
        (c, out)
    }

    /// Runs a task's windows, with the AVX2 kernel if `wide`. Both
    /// kernels are this code compiled twice: AVX2 only widens the vectors
    /// (no fused multiply-add, every value computed in the same order), so
    /// the result has the same bits on any x86-64, as the tests check.
    fn run_windows(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
        wide: bool,
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if wide && wide_available() {
            // SAFETY: the CPU has AVX2, checked on the line above.
            #[allow(unsafe_code)]
            let sse = unsafe { self.run_windows_avx2(w, tail, model, g, buf) };
            return sse;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = wide;
        self.run_windows_plain(w, tail, model, g, buf)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_windows_avx2(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        self.run_windows_plain(w, tail, model, g, buf)
    }

    #[inline(always)]
    fn run_windows_plain(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        let mut sse = 0.0;
        for &(i, a, b) in w.tasks {
            sse += self.window(w, tail, model, &self.seqs[i], a, b, g, buf);
        }
        sse
    }
}

thread_local! {
    /// Each thread's [`Buffers`] for [`StateProblem::window`].
    static SCRATCH: std::cell::Cell<Buffers> = std::cell::Cell::new(Buffers::default());
}
