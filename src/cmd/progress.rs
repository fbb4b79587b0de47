//! The terminal's side of a run: an indicatif progress bar per stage and Ctrl-C as a request to
//! stop (the run then writes a checkpoint), attached to the driver as a [`RunObserver`].

use crate::run::{RunObserver, RunState, SeriesRow, StageKind, Stopping};
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by SIGINT (Ctrl-C): the run stops after the current step and writes a checkpoint.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Installs the SIGINT handler once: the handler only sets a flag (async-signal-safe).
pub fn install_interrupt_handler() {
    extern "C" fn on_sigint(_: libc::c_int) {
        INTERRUPTED.store(true, Ordering::SeqCst);
    }
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: the handler touches one atomic and nothing else.
        unsafe {
            libc::signal(
                libc::SIGINT,
                on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t,
            );
        }
    });
}

/// Whether Ctrl-C has been pressed since the handler was installed.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// A run's progress on the terminal (when `shown`) and its stop request from Ctrl-C (always).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    pub fn new(shown: bool) -> Progress {
        let bar = shown.then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix:>11} [{bar:36}] {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b
        });
        Progress { bar }
    }
}

impl RunObserver for Progress {
    fn stage_started(&mut self, state: &RunState) {
        if let Some(b) = &self.bar {
            // The free stage reads "run" on the bar.
            let name = match state.stage_kind() {
                StageKind::Free => "run",
                kind => kind.name(),
            };
            b.set_prefix(name);
            b.set_length(state.stage_total);
            b.set_position(state.stage_step);
            b.reset_eta();
        }
    }

    fn row_added(&mut self, r: &SeriesRow) {
        if let Some(b) = &self.bar {
            b.set_message(format!(
                "P_w {:.3e} Pa  μ_eff {:.3}  γ {:.3}",
                r.p_wall, r.mu_eff, r.strain
            ));
        }
    }

    fn stepped(&mut self, state: &RunState) {
        if let Some(b) = &self.bar {
            b.set_position(state.stage_step);
        }
    }

    fn next_look(&self, _state: &RunState) -> u64 {
        u64::MAX
    }

    fn stop_requested(&mut self) -> bool {
        interrupted()
    }

    fn stopping(&mut self, why: Stopping) {
        if let Some(b) = &self.bar {
            b.abandon_with_message(match why {
                Stopping::Interrupted => "interrupted: writing a checkpoint",
                Stopping::Fault => "fault: writing the last good state",
            });
        }
    }

    fn finished(&mut self, _state: &RunState) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
