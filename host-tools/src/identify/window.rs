//! Training windows: how long a stage's windows are ([`Window`]) and how
//! a sequence is cut into them ([`half_overlapping`]), the same for every
//! model kind that trains on free-run windows.

/// How long a training window is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Window {
    /// This many seconds (at least two samples).
    Seconds(f64),
    /// The whole sequence.
    Whole,
}

impl Window {
    /// `0` is the whole sequence, any other value seconds.
    pub fn from_seconds(s: f64) -> Window {
        if s <= 0.0 {
            Window::Whole
        } else {
            Window::Seconds(s)
        }
    }

    /// Samples of a window at sample time `dt` in a sequence of `n`.
    pub(crate) fn samples(self, dt: f64, n: usize) -> usize {
        match self {
            Window::Seconds(s) => ((s / dt).round() as usize).clamp(2, n.max(2)),
            Window::Whole => n.max(2),
        }
    }

    /// Its description in progress lines.
    pub fn label(self) -> String {
        match self {
            Window::Seconds(s) => format!("{} s windows", crate::data::sequences::short(s)),
            Window::Whole => "whole-sequence windows".into(),
        }
    }
}

/// Windows `(start, end)` of `w` samples (at least two, at most `n`) over
/// a sequence of `n` samples: each starting half a window after the one
/// before, the last one ending at the sequence's end.
pub fn half_overlapping(n: usize, w: usize) -> Vec<(usize, usize)> {
    let w = w.min(n).max(2);
    let mut out = vec![];
    let mut k = 0;
    while k + 1 < n {
        out.push((k, (k + w).min(n)));
        if k + w >= n {
            break;
        }
        k += w / 2;
    }
    out
}
