//! A progress line on stderr with the time left, for long sweeps.
//!
//! Written here rather than taken from `indicatif`: it needs one counter, one line and a
//! rate, which is some forty lines, and the workspace keeps to its declared dependencies.

use std::io::{IsTerminal, Write};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Counts finished samples; [`Progress::report`] draws the line until [`Progress::finish`].
#[derive(Debug)]
pub struct Progress {
    total: usize,
    done: AtomicUsize,
    finished: AtomicBool,
    start: Instant,
}

impl Progress {
    /// A counter for `total` samples, started now.
    pub fn new(total: usize) -> Progress {
        Progress {
            total,
            done: AtomicUsize::new(0),
            finished: AtomicBool::new(false),
            start: Instant::now(),
        }
    }

    /// One more sample done.
    pub fn tick(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }

    /// Stops [`Progress::report`].
    pub fn finish(&self) {
        self.finished.store(true, Ordering::Release);
    }

    /// `done/total (p %), t s elapsed, about r s left`.
    fn line(&self) -> String {
        let done = self.done.load(Ordering::Relaxed);
        let elapsed = self.start.elapsed().as_secs_f64();
        let left = if done == 0 {
            "time left unknown".to_string()
        } else {
            let rate = elapsed / done as f64;
            format!(
                "about {:.1} s left",
                rate * (self.total - done.min(self.total)) as f64
            )
        };
        format!(
            "sweep: {done}/{} ({:.0} %), {elapsed:.1} s elapsed, {left}",
            self.total,
            100.0 * done as f64 / self.total.max(1) as f64
        )
    }

    /// Draws the progress line on stderr until [`Progress::finish`]: rewritten in place 5 times a
    /// second on a terminal, otherwise one line per tenth of the samples. Run it on its own
    /// thread.
    pub fn report(&self) {
        let mut err = std::io::stderr();
        let terminal = err.is_terminal();
        let mut printed_tenths = 0;
        let mut last = Instant::now();
        while !self.finished.load(Ordering::Acquire) {
            std::thread::sleep(Duration::from_millis(20));
            if last.elapsed() < Duration::from_millis(200) {
                continue;
            }
            last = Instant::now();
            if terminal {
                let _ = write!(err, "\r{}\x1b[K", self.line());
            } else {
                let tenths = 10 * self.done.load(Ordering::Relaxed) / self.total.max(1);
                if tenths > printed_tenths && tenths < 10 {
                    printed_tenths = tenths;
                    let _ = writeln!(err, "{}", self.line());
                }
            }
        }
        if terminal {
            let _ = writeln!(err, "\r{}\x1b[K", self.line());
        }
    }
}
