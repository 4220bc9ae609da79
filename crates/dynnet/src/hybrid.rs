//! The hybrid model: a [`Physics`] model in series with a [`StateSpace`]
//! residual driven by the same inputs,
//!
//! ```text
//! y(k) = y_phys(k) + m ⊙ y_res(k)
//! ```
//!
//! where `m` is the output mask (bit `i` set: the residual corrects output
//! `i`). Both parts are bounded for every parameter value their loaders
//! accept (the physics model is passive, the residual's state is clamped),
//! and the residual does not read the physics model's state, so the sum is
//! bounded too. The residual starts from zero (at the start of a run the
//! physics model is at the measured state: nothing to correct yet).

use crate::network::StepError;
use crate::physics::{PhysState, Physics};
use crate::real::Real;
use crate::statespace::StateSpace;

/// Adds the residual `res` to the outputs `y` the mask selects.
#[inline(always)]
pub fn correct<T: Real>(y: &mut [T], res: &[T], mask: u8) {
    for (i, (v, r)) in y.iter_mut().zip(res).enumerate() {
        if mask >> i & 1 != 0 {
            *v = *v + *r;
        }
    }
}

/// The residual's state at the start of a run: zero, as the residual's
/// sanitising step sees it.
pub fn residual_start<T: Real, const NX: usize>() -> [T; NX] {
    [T::zero(); NX]
}

/// One sample of the hybrid model: the physics model's state `ps` and the
/// residual's state `rs` advance under the inputs `u`; `y` gets the
/// outputs before the step (as each part reports them), corrected by the
/// mask. A non-finite input is refused (the physics state unchanged).
pub fn step<T: Real, const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    physics: &Physics<T>,
    residual: &StateSpace<T, NX, NU, H, H2>,
    mask: u8,
    ps: &mut PhysState<T>,
    rs: &mut [T; NX],
    u: &[T],
    y: &mut [T],
) -> Result<(), StepError> {
    let mut r = [T::zero(); 6];
    physics.step_state(ps, u, y)?;
    residual.step_state(rs, u, &mut r)?;
    correct(y, &r, mask);
    Ok(())
}
