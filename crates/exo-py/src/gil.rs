//! One way for a binding to run core work: without the GIL, errors mapped, Ctrl-C
//! answered while it runs (the role of polars' `EnterPolarsExt::enter_polars`).

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use exo_core::sim::Watch;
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
    enter_core_with(py, None, |stop, _| work(stop))
}

/// A Python callable `progress(done, total)` told how far a run has come.
pub struct Progress {
    callback: Py<PyAny>,
    total: usize,
}

impl Progress {
    /// Reports to `callback` against `total` steps.
    pub fn new(callback: Py<PyAny>, total: usize) -> Self {
        Self { callback, total }
    }

    /// Calls `progress(done, total)`; its exception, if any, is returned.
    pub fn report(&self, py: Python<'_>, done: usize) -> PyResult<()> {
        self.callback.bind(py).call1((done, self.total)).map(|_| ())
    }
}

/// A run's watch that also publishes the step it has reached, for a progress callback
/// read from another thread. One relaxed store per step: a plain write, nothing the
/// step's hundreds of nanoseconds notice (and only used when progress is asked for).
pub struct Counted<'a> {
    /// Set when the run must stop (Ctrl-C, or the callback raised).
    pub stop: &'a AtomicBool,
    /// Steps completed so far.
    pub done: &'a AtomicUsize,
}

impl Watch for Counted<'_> {
    #[inline]
    fn check(&mut self, step: usize) -> ControlFlow<(), usize> {
        self.done.store(step, Ordering::Relaxed);
        if self.stop.load(Ordering::Relaxed) {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(step + 1)
        }
    }
}

/// [`enter_core`] that also gives `work` a step counter and, with `progress`, calls it
/// from the polling thread (with the GIL) every [`POLL`] the counter has moved. An
/// exception from the callback stops the work as Ctrl-C does and is returned.
pub fn enter_core_with<T, F>(py: Python<'_>, progress: Option<&Progress>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce(&AtomicBool, &AtomicUsize) -> T + Send,
{
    let stop = AtomicBool::new(false);
    let done = AtomicUsize::new(0);
    let mut interrupt: Option<PyErr> = None;
    let mut reported = 0usize;
    let out = py.detach(|| {
        std::thread::scope(|scope| {
            let (finished_tx, finished) = mpsc::channel::<()>();
            let (stop, done) = (&stop, &done);
            let worker = scope.spawn(move || {
                let out = work(stop, done);
                // The receiver outlives the worker (joined below); a send cannot fail.
                let _ = finished_tx.send(());
                out
            });
            while let Err(mpsc::RecvTimeoutError::Timeout) = finished.recv_timeout(POLL) {
                if interrupt.is_some() {
                    continue;
                }
                let now = done.load(Ordering::Relaxed);
                let checked = Python::attach(|py| {
                    py.check_signals()?;
                    match progress {
                        Some(p) if now > reported => p.report(py, now),
                        _ => Ok(()),
                    }
                });
                reported = reported.max(now);
                if let Err(e) = checked {
                    interrupt = Some(e);
                    stop.store(true, Ordering::Relaxed);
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
