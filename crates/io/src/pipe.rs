//! Standard output that may be a closed pipe: `rovnet … | head` ends
//! quietly, as every Unix tool does when its reader has gone, instead of
//! panicking in `println!`.
//!
//! [`outln!`](crate::outln) and [`out!`](crate::out) print to standard
//! output; when the reader has gone, the staged outputs not yet committed
//! are removed and the process exits with [`EXIT_BROKEN_PIPE`] without a
//! word (any other failure, such as a full disk behind `>`, is an error on
//! stderr, exit 1). [`install`] makes every other print (`eprintln!` to a
//! closed stderr, a dependency's `println!`) end the same way instead of
//! panicking.

use std::io::Write;

/// The exit status when the reader of standard output has gone (128 +
/// SIGPIPE, what a process killed by the signal reports).
pub const EXIT_BROKEN_PIPE: i32 = 141;

/// Set once an output was written to standard output (`--out -`,
/// `/dev/stdout`): what the command prints afterwards goes to stderr, so
/// that the output stays what it is (a CSV, a model file).
static TAKEN: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Marks standard output as holding an output (see [`out`]).
pub(crate) fn taken() {
    TAKEN.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Ends the process quietly after the reader of an output has gone.
pub fn broken() -> ! {
    crate::atomic::remove_temporaries();
    std::process::exit(EXIT_BROKEN_PIPE)
}

/// Writes `args` (and a newline) to standard output (see the module docs),
/// or to stderr once an output went to standard output.
pub fn out(args: std::fmt::Arguments<'_>, newline: bool) {
    if TAKEN.load(std::sync::atomic::Ordering::SeqCst) {
        let mut e = std::io::stderr().lock();
        let _ = e.write_fmt(args);
        if newline {
            let _ = e.write_all(b"\n");
        }
        return;
    }
    let mut o = std::io::stdout().lock();
    let r = o
        .write_fmt(args)
        .and_then(|_| if newline { o.write_all(b"\n") } else { Ok(()) })
        .and_then(|_| o.flush());
    match r {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => broken(),
        Err(e) => {
            let _ = writeln!(
                std::io::stderr(),
                "error: cannot write to standard output: {e}"
            );
            crate::atomic::remove_temporaries();
            std::process::exit(1)
        }
    }
}

/// `println!` to standard output that ends quietly at a closed pipe.
#[macro_export]
macro_rules! outln {
    () => {
        $crate::pipe::out(format_args!(""), true)
    };
    ($($t:tt)*) => {
        $crate::pipe::out(format_args!($($t)*), true)
    };
}

/// `print!` to standard output that ends quietly at a closed pipe.
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => {
        $crate::pipe::out(format_args!($($t)*), false)
    };
}

/// Makes a print that fails on a closed pipe (a `println!` or
/// `eprintln!` anywhere) end the process quietly as [`broken`] does,
/// instead of with a panic and a backtrace.
pub fn install() {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        // std's print macros panic with "failed printing to stdout: …".
        if msg.starts_with("failed printing to") && msg.contains("Broken pipe") {
            broken();
        }
        previous(info);
    }));
}
