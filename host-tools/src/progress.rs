//! Progress for long jobs: an `indicatif` bar on a terminal, plain log lines
//! on stderr otherwise (indicatif hides itself when stderr is not a TTY).

use std::io::IsTerminal;
use std::time::Instant;

/// A progress reporter over `len` units.
#[derive(Debug)]
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    label: String,
    len: u64,
    next_log: u64,
    last_log: Option<Instant>,
    start: Instant,
    quiet: bool,
}

impl Progress {
    /// A bar (terminal) or plain lines at every 10 % and at least every
    /// 30 s (otherwise).
    pub fn new(len: u64, label: &str) -> Progress {
        let bar = if std::io::stderr().is_terminal() {
            let b = indicatif::ProgressBar::new(len);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix:>10} [{bar:40}] {percent:>3}% {msg} eta {eta}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b.set_prefix(label.to_string());
            Some(b)
        } else {
            None
        };
        Progress {
            bar,
            label: label.to_string(),
            len: len.max(1),
            next_log: 0,
            last_log: None,
            start: Instant::now(),
            quiet: false,
        }
    }

    /// No output at all (tests, nested jobs).
    pub fn hidden() -> Progress {
        let mut p = Progress::new(1, "");
        if let Some(b) = p.bar.take() {
            b.finish_and_clear();
        }
        p.quiet = true;
        p
    }

    /// Sets the position and a message.
    pub fn set(&mut self, pos: u64, msg: &str) {
        if self.quiet {
            return;
        }
        if let Some(b) = &self.bar {
            b.set_position(pos);
            b.set_message(msg.to_string());
        } else if pos >= self.next_log && self.start.elapsed().as_secs_f64() > 0.5
            || pos >= self.len && self.next_log <= self.len
            || self
                .last_log
                .is_some_and(|t| t.elapsed().as_secs_f64() >= 30.0)
        {
            self.last_log = Some(Instant::now());
            eprintln!(
                "{}: {:>3}% {}",
                self.label,
                100 * pos.min(self.len) / self.len,
                msg
            );
            self.next_log = pos + self.len / 10;
        }
    }

    /// A line that does not disturb the bar.
    pub fn println(&self, line: &str) {
        if self.quiet {
            return;
        }
        match &self.bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// Ends the progress display and clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
