//! A progress line for the design and certificate stages: when a stage is still working after
//! [`FIRST`], one line on stderr names it and what it is at, then one every [`EVERY`]. A watch
//! made quiet prints nothing. The stages bound their own work; this only says what is slow.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Silence before the first line of a stage.
pub const FIRST: Duration = Duration::from_secs(1);
/// Between the lines that follow.
pub const EVERY: Duration = Duration::from_secs(5);

#[derive(Default)]
struct State {
    stage: String,
    note: String,
    started: Option<Instant>,
    done: bool,
}

struct Shared {
    state: Mutex<State>,
    wake: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic elsewhere while holding the lock leaves a readable state: keep using it.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The watch over the stages of one command; it stops its thread when dropped.
pub struct Watch {
    shared: Option<Arc<Shared>>,
    thread: Option<JoinHandle<()>>,
}

impl Watch {
    /// A watch that prints (unless `quiet`).
    pub fn new(quiet: bool) -> Watch {
        if quiet {
            return Watch::silent();
        }
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            wake: Condvar::new(),
        });
        let theirs = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("progress".into())
            .spawn(move || watch(&theirs))
            .ok();
        Watch {
            shared: Some(shared),
            thread,
        }
    }

    /// A watch that never prints (library callers, tests, `--quiet`).
    pub fn silent() -> Watch {
        Watch {
            shared: None,
            thread: None,
        }
    }

    /// A new stage starts now.
    pub fn stage(&self, name: &str) {
        if let Some(s) = &self.shared {
            let mut state = s.lock();
            state.stage = name.to_string();
            state.note.clear();
            state.started = Some(Instant::now());
            s.wake.notify_all();
        }
    }

    /// Where the current stage is (printed with its next line).
    pub fn note(&self, note: String) {
        if let Some(s) = &self.shared {
            s.lock().note = note;
        }
    }

    /// The current stage is over.
    pub fn done(&self) {
        if let Some(s) = &self.shared {
            s.lock().started = None;
        }
    }
}

impl Drop for Watch {
    fn drop(&mut self) {
        if let Some(s) = &self.shared {
            s.lock().done = true;
            s.wake.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn watch(shared: &Shared) {
    let mut state = shared.lock();
    let mut printed: Option<(Instant, Instant)> = None;
    loop {
        if state.done {
            return;
        }
        let Some(started) = state.started else {
            state = shared
                .wake
                .wait(state)
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            continue;
        };
        // The next line is due FIRST after the stage began, then EVERY after the last line.
        let due = match printed {
            Some((stage, last)) if stage == started => last + EVERY,
            _ => started + FIRST,
        };
        let now = Instant::now();
        if now >= due {
            let note = if state.note.is_empty() {
                String::new()
            } else {
                format!(" ({})", state.note)
            };
            runtime::eprint_line(&format!(
                "computing {}: {:.1} s so far{note}",
                state.stage,
                (now - started).as_secs_f64()
            ));
            printed = Some((started, now));
            continue;
        }
        state = shared
            .wake
            .wait_timeout(state, due - now)
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .0;
    }
}
