//! The boundedness check a fit runs before it writes a model file: the
//! 30-minute free run at held and random inputs, against the training
//! data's ranges, and the error when the model fails it.

use crate::error::{bail, Result};
use std::path::Path;

/// The 30-minute boundedness check of a model file's bytes, holding the
/// inputs (rows of training inputs) at their extremes and bounding the
/// outputs (rows of training outputs) by their largest magnitudes; with
/// its one-line description.
pub(crate) fn stability_of<'a>(
    bytes: &[u8],
    out: &Path,
    inputs: impl Iterator<Item = &'a Vec<f64>> + Clone,
    outputs: impl Iterator<Item = &'a [f64]>,
) -> Result<(crate::identify::stability::Stability, String)> {
    let mut m = crate::identify::model::load_model_bytes(out, bytes)?;
    let (range, _) = crate::identify::stability::ranges(inputs.clone().cloned());
    let levels = m
        .input_levels
        .clone()
        .unwrap_or_else(|| crate::identify::stability::input_levels(inputs.cloned()));
    let (_, absmax) = crate::identify::stability::ranges(outputs.map(<[f64]>::to_vec));
    let st = crate::identify::stability::stability(&mut m, &range, &levels, &absmax, 1800.0);
    let text = crate::identify::stability::stability_text(&st, &m.outputs, &m.output_units);
    Ok((st, text))
}

/// [`stability_of`], and an error (no model written) when the model fails
/// the check, unless `allow`.
pub(crate) fn check_bounded<'a>(
    bytes: &[u8],
    out: &Path,
    inputs: impl Iterator<Item = &'a Vec<f64>> + Clone,
    outputs: impl Iterator<Item = &'a [f64]>,
    allow: bool,
) -> Result<crate::identify::stability::Stability> {
    let (st, text) = stability_of(bytes, out, inputs, outputs)?;
    require_bounded(&st, &text, allow)?;
    Ok(st)
}

/// [`stability_of`] a state-space model against its training data (the
/// outputs are the leading `n_out` states).
pub(crate) fn ss_stability(
    bytes: &[u8],
    out: &Path,
    pr: &crate::identify::state_space::StateProblem,
    n_out: usize,
) -> Result<(crate::identify::stability::Stability, String)> {
    stability_of(
        bytes,
        out,
        pr.seqs().iter().flat_map(|s| &s.u),
        pr.seqs()
            .iter()
            .flat_map(|s| s.x.iter().map(move |r| &r[..n_out])),
    )
}

/// An error when `st` failed the boundedness check, unless `allow`.
pub(crate) fn require_bounded(
    st: &crate::identify::stability::Stability,
    text: &str,
    allow: bool,
) -> Result<()> {
    if !st.bounded {
        if allow {
            // Also a training stopped by Ctrl-C: the best model so far is
            // written, unchecked, for the user to train on.
            eprintln!("warning: the model is {text}; written anyway (--allow-unbounded, or the training was stopped)");
        } else {
            bail!(
                "the trained model is {text} in the 30-minute check at zero, full ± and random input: not written (--allow-unbounded writes it anyway; more data, --restarts or a smaller --hidden usually help)"
            );
        }
    }
    Ok(())
}
