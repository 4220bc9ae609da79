//! One handler for Ctrl-C (SIGINT), SIGTERM and SIGHUP.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

/// The exit status after a signal (128 + SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
static GRACEFUL: AtomicUsize = AtomicUsize::new(0);

fn flag() -> &'static Arc<AtomicBool> {
    FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)))
}

/// Installs the handler (once; later calls do nothing). Without a job that
/// stops gracefully, a signal removes the temporary files of unfinished
/// writes and exits with [`EXIT_INTERRUPTED`]. With one
/// ([`stop_flag`]), the first signal sets the flag and prints `message`; a
/// second one exits as above.
pub fn install() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        let f = flag().clone();
        let _ = ctrlc::set_handler(move || {
            if GRACEFUL.load(Ordering::SeqCst) > 0 && !f.swap(true, Ordering::SeqCst) {
                eprintln!("\ninterrupted: stopping after this iteration (the best model so far will be written; again to quit at once)");
                return;
            }
            crate::atomic::remove_temporaries();
            eprintln!("\ninterrupted: stopped, nothing half-written left behind");
            std::process::exit(EXIT_INTERRUPTED);
        });
    });
}

/// The stop flag of a job that stops cleanly at a signal (e.g. training
/// after its current iteration). Installs the handler.
pub fn stop_flag() -> Arc<AtomicBool> {
    install();
    GRACEFUL.fetch_add(1, Ordering::SeqCst);
    flag().clone()
}

/// Whether a signal has asked to stop.
pub fn stopped() -> bool {
    flag().load(Ordering::SeqCst)
}
