//! The runtime form of θ: the parametrisation's explicit model mapped to
//! dynnet's runtime weights (the states in runtime order, the increments
//! in normalised units), and gradients with respect to those weights
//! pulled back to the explicit model.

use super::*;

impl StateProblem {
    /// `Δt·S/σ_x` per state: the runtime increment's scale in normalised
    /// units.
    fn delta(&self) -> Vec<f64> {
        let nx = self.shape.nx;
        let nu = self.shape.nu;
        let f = &self.fixed;
        (0..nx)
            .map(|i| self.dt * f[2 * nx + 2 * nu + i] / f[nx + i])
            .collect()
    }

    /// The runtime trainable parameters (`W₁ b₁ W₂ b₂ L`, the tail of the
    /// runtime layout) of an explicit model.
    pub(super) fn runtime_tail(&self, ex: &Explicit) -> Vec<f64> {
        let dynnet::StateSpaceShape { nx, nu, h, .. } = self.shape;
        let delta = self.delta();
        let inv = self.inverse_perm();
        let mut t = Vec::with_capacity(h * (nx + nu) + h + nx * h + nx + nx * (nx + nu));
        for j in 0..h {
            t.extend((0..nx).map(|i| ex.w1[(j, inv[i])]));
            t.extend((0..nu).map(|l| ex.u1[(j, l)]));
        }
        t.extend(ex.b1.iter());
        for i in 0..nx {
            t.extend((0..h).map(|j| ex.bz[(inv[i], j)] / delta[i]));
        }
        t.extend((0..nx).map(|i| ex.b[inv[i]] / delta[i]));
        for i in 0..nx {
            let k = inv[i];
            t.extend((0..nx).map(|i2| {
                let eye = if i2 == i { 1.0 } else { 0.0 };
                (ex.a[(k, inv[i2])] - eye) / delta[i]
            }));
            t.extend((0..nu).map(|l| ex.bu[(k, l)] / delta[i]));
        }
        t
    }

    /// The gradient with respect to the explicit model of a gradient `g`
    /// with respect to the runtime tail ([`StateProblem::runtime_tail`]).
    pub(super) fn explicit_grad(&self, g: &[f64]) -> Explicit {
        let dynnet::StateSpaceShape { nx, nu, h, .. } = self.shape;
        let delta = self.delta();
        let inv = self.inverse_perm();
        let mut gx = Explicit::zeros(&self.dims);
        let ni = nx + nu;
        for j in 0..h {
            for i in 0..nx {
                gx.w1[(j, inv[i])] = g[j * ni + i];
            }
            for l in 0..nu {
                gx.u1[(j, l)] = g[j * ni + nx + l];
            }
        }
        let mut it = h * ni;
        for j in 0..h {
            gx.b1[j] = g[it + j];
        }
        it += h;
        for i in 0..nx {
            for j in 0..h {
                gx.bz[(inv[i], j)] = g[it + i * h + j] / delta[i];
            }
        }
        it += nx * h;
        for i in 0..nx {
            gx.b[inv[i]] = g[it + i] / delta[i];
        }
        it += nx;
        for i in 0..nx {
            for i2 in 0..nx {
                gx.a[(inv[i], inv[i2])] = g[it + i * ni + i2] / delta[i];
            }
            for l in 0..nu {
                gx.bu[(inv[i], l)] = g[it + i * ni + nx + l] / delta[i];
            }
        }
        gx
    }

    /// `inv[i]`: the parametrisation's index of runtime state `i`.
    pub(super) fn inverse_perm(&self) -> Vec<usize> {
        let mut inv = vec![0; self.perm.len()];
        for (k, &i) in self.perm.iter().enumerate() {
            inv[i] = k;
        }
        inv
    }

    /// The runtime parameter vector for θ (`None` where θ has no finite
    /// model).
    pub fn runtime(&self, theta: &[f64]) -> Option<Vec<f64>> {
        let mut p = self.fixed.clone();
        let (ex, _) = self.dims.explicit(&theta[..self.n_model_params()])?;
        p.extend(self.runtime_tail(&ex));
        Some(p)
    }

    /// The runtime model for θ, or `None` when θ has no model dynnet
    /// accepts (a trial point of the line search can be far out).
    pub fn model(&self, theta: &[f64]) -> Option<Box<HostStateSpace>> {
        let p = self.runtime(theta)?;
        HostStateSpace::from_flat(self.shape, self.dt, &p)
            .ok()
            .map(Box::new)
    }
}
