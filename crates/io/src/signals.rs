//! One handler for Ctrl-C (SIGINT), SIGTERM and SIGHUP.
//!
//! Outside a graceful phase a signal ends the process at once: the staged
//! outputs and temporary files of unfinished writes are removed (a commit
//! in progress is finished first), so the user's earlier files are as they
//! were, and the exit status is [`EXIT_INTERRUPTED`]. Inside one
//! ([`graceful`]: training, a data-sufficiency run, the demo's stages) the
//! first signal only sets the stop flag and says what will happen; the job
//! stops at its next safe point, keeps what is complete and says so, and
//! the command exits with [`EXIT_INTERRUPTED`]. A second signal ends the
//! process at once as above.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

/// The exit status after a signal (128 + SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
/// The messages of the graceful phases in progress, innermost last.
static GRACEFUL: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
/// Held while outputs are committed: the handler waits for it.
static COMMIT: Mutex<()> = Mutex::new(());

fn flag() -> &'static Arc<AtomicBool> {
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// A line on stderr that never panics (stderr may be a closed pipe).
fn say(s: &str) {
    let _ = writeln!(std::io::stderr(), "{s}");
}

/// Installs the handler (once; later calls do nothing).
pub fn install() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        let f = flag().clone();
        let _ = ctrlc::set_handler(move || {
            let phase = GRACEFUL.lock().ok().and_then(|g| g.last().copied());
            if let Some(msg) = phase {
                if !f.swap(true, Ordering::SeqCst) {
                    say(&format!("\ninterrupted: {msg} (again to quit at once)"));
                    return;
                }
            }
            f.store(true, Ordering::SeqCst);
            let _held = COMMIT.lock();
            crate::atomic::remove_temporaries();
            say(&format!(
                "\ninterrupted: stopped; {}",
                if crate::outputs::committed() {
                    "the outputs already written are complete"
                } else {
                    "nothing was written and no earlier file was changed"
                }
            ));
            std::process::exit(EXIT_INTERRUPTED);
        });
    });
}

/// A graceful phase: while the guard lives, the first signal sets the stop
/// flag and prints `message` (what the job will do: "stopping after this
/// iteration: the best model so far will be written"). Installs the
/// handler.
#[derive(Debug)]
#[must_use = "the phase ends when the guard is dropped"]
pub struct Graceful(());

/// Starts a graceful phase (see [`Graceful`]).
pub fn graceful(message: &'static str) -> Graceful {
    install();
    if let Ok(mut g) = GRACEFUL.lock() {
        g.push(message);
    }
    Graceful(())
}

impl Drop for Graceful {
    fn drop(&mut self) {
        if let Ok(mut g) = GRACEFUL.lock() {
            g.pop();
        }
    }
}

/// The stop flag a long job polls (e.g. the trainer after each iteration).
pub fn stop_flag() -> Arc<AtomicBool> {
    flag().clone()
}

/// Whether a signal has asked to stop.
pub fn stopped() -> bool {
    flag().load(Ordering::SeqCst)
}

/// Holds the handler off while outputs are committed.
pub(crate) fn committing() -> MutexGuard<'static, ()> {
    COMMIT.lock().unwrap_or_else(|e| e.into_inner())
}
