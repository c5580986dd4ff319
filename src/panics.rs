//! Caught panics with their message and source location: a panic inside a
//! case is a bug, recorded as such (`status = "panicked"`), never mistaken
//! for a rejection.
//!
//! [`catch`] runs a closure under `catch_unwind`; a process-wide panic hook
//! (installed once, chaining to the hook that was there before) records the
//! message and `file:line:column` of a panic raised inside it, and prints
//! nothing then (the caller reports it), except the backtrace when
//! `RUST_BACKTRACE` asks for one. Panics outside [`catch`] reach the previous
//! hook unchanged.

use std::cell::{Cell, RefCell};
use std::panic::{AssertUnwindSafe, PanicHookInfo};
use std::sync::Once;

/// A panic caught by [`catch`].
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct CaughtPanic {
    /// The panic's message.
    pub message: String,
    /// Where it was raised: `src/fracture/cut/trace.rs:120:9` (empty when unknown).
    pub location: String,
}

impl std::fmt::Display for CaughtPanic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.location.is_empty() {
            write!(f, "panicked: {}", self.message)
        } else {
            write!(f, "panicked at {}: {}", self.location, self.message)
        }
    }
}

thread_local! {
    /// Depth of [`catch`] scopes on this thread.
    static CATCHING: Cell<u32> = const { Cell::new(0) };
    /// The last panic raised in a scope on this thread.
    static LAST: RefCell<Option<CaughtPanic>> = const { RefCell::new(None) };
}

static HOOK: Once = Once::new();

fn install_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info: &PanicHookInfo<'_>| {
            if CATCHING.with(Cell::get) == 0 {
                return previous(info);
            }
            let caught = CaughtPanic {
                message: payload_message(info.payload()),
                location: info
                    .location()
                    .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()))
                    .unwrap_or_default(),
            };
            let bt = std::backtrace::Backtrace::capture();
            if bt.status() == std::backtrace::BacktraceStatus::Captured {
                eprintln!("{caught}\n{bt}");
            }
            LAST.with(|l| *l.borrow_mut() = Some(caught));
        }));
    });
}

/// The message of a panic payload (`&str` or `String`; anything else is "unknown panic").
pub fn payload_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Run `f`, turning a panic into a [`CaughtPanic`] with its message and location.
pub fn catch<T>(f: impl FnOnce() -> T) -> Result<T, CaughtPanic> {
    install_hook();
    CATCHING.with(|c| c.set(c.get() + 1));
    let r = std::panic::catch_unwind(AssertUnwindSafe(f));
    CATCHING.with(|c| c.set(c.get() - 1));
    r.map_err(|payload| {
        LAST.with(|l| l.borrow_mut().take())
            .unwrap_or_else(|| CaughtPanic {
                message: payload_message(payload.as_ref()),
                location: String::new(),
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_is_caught_with_its_message_and_location() {
        let line = line!() + 1;
        let r: Result<(), _> = catch(|| panic!("boom {}", 7));
        let p = r.unwrap_err();
        assert_eq!(p.message, "boom 7");
        assert!(
            p.location.starts_with(&format!("src/panics.rs:{line}:")),
            "{}",
            p.location
        );
        assert_eq!(catch(|| 5), Ok(5));
    }

    #[test]
    fn an_index_out_of_bounds_names_its_line() {
        let v: Vec<u32> = Vec::new();
        let p = catch(|| v[std::hint::black_box(3)]).unwrap_err();
        assert!(p.message.contains("index out of bounds"), "{}", p.message);
        assert!(p.location.starts_with("src/panics.rs:"), "{}", p.location);
    }
}
