//! SIGINT/SIGTERM: a flag the loops poll, so that the run ends between ticks and the
//! iceoryx2 ports and node are dropped (their resources removed) on the way out.

use std::sync::atomic::{AtomicBool, Ordering};

use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};

static REQUESTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    // Only an atomic store: async-signal-safe.
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Installs the handlers. Without SA_RESTART, so that a sleep returns at once.
pub(crate) fn install() -> nix::Result<()> {
    let action = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores into an atomic.
        unsafe { sigaction(sig, &action) }?;
    }
    Ok(())
}

/// True once SIGINT or SIGTERM arrived (it stays true).
pub(crate) fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}
