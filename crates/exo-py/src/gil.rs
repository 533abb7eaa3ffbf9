//! One way for a binding to run core work: without the GIL, errors mapped, Ctrl-C
//! answered while it runs (the role of polars' `EnterPolarsExt::enter_polars`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use pyo3::prelude::*;

/// How often the calling thread looks for a pending signal while the work runs. The
/// work checks the stop flag before every step, so a run stops within this plus one
/// step of Ctrl-C (a step is at most about 10 ms at the largest memory and substeps).
const POLL: Duration = Duration::from_millis(20);

/// Runs `work` on a scoped worker thread with the GIL released, while the calling thread
/// runs Python's signal handlers every [`POLL`]. When a handler raises (Ctrl-C:
/// `KeyboardInterrupt`), the flag passed to `work` is set, the work is waited for — runs
/// see the flag at their next step and stop with `Interrupted` — and the handler's
/// exception is returned instead of the work's result.
///
/// The work runs on another thread because Python runs signal handlers only on the main
/// thread, which must therefore stay free to ask for them.
pub fn enter_core<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&AtomicBool) -> T + Send,
{
    let stop = AtomicBool::new(false);
    let mut interrupt: Option<PyErr> = None;
    let out = py.detach(|| {
        std::thread::scope(|scope| {
            let (done, finished) = mpsc::channel::<()>();
            let stop = &stop;
            let worker = scope.spawn(move || {
                let out = work(stop);
                // The receiver outlives the worker (joined below); a send cannot fail.
                let _ = done.send(());
                out
            });
            while let Err(mpsc::RecvTimeoutError::Timeout) = finished.recv_timeout(POLL) {
                if interrupt.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        interrupt = Some(e);
                        stop.store(true, Ordering::Relaxed);
                    }
                }
            }
            worker.join()
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    out.map_err(|_| {
        pyo3::exceptions::PyRuntimeError::new_err("exoctl: a core worker thread panicked")
    })
}
