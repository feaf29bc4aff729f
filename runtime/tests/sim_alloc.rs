//! The simulator's loop allocates nothing per period: a run's allocations (set-up, the
//! record vector reserved once, the summary) must not grow with the number of periods.
//!
//! Checked with a counting global allocator, which needs `unsafe` (implementing
//! `GlobalAlloc`); it only forwards to the system allocator and counts calls made on the
//! armed thread, so tests running in parallel do not disturb each other.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use runtime::camera::N_POINTS;
use runtime::sim::{LawKind, Overrides, Scenario, run};

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // try_with: the allocator may run during thread teardown, after the TLS is gone.
    let _ = ARMED.try_with(|a| {
        if a.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    COUNT.with(|c| c.get())
}

fn scenario(file: &str, law: LawKind, planner: bool, duration: f64) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(file);
    let o = Overrides {
        law: Some(law),
        planner: Some(planner),
        duration: Some(duration),
        ..Overrides::default()
    };
    Scenario::load(&path, &o).unwrap()
}

#[test]
fn allocations_do_not_grow_with_the_run_length() {
    if N_POINTS != 4 {
        eprintln!("skipped: the scenario files have 4 points, the kernels {N_POINTS}");
        return;
    }
    for (file, short, long) in [
        ("paper-simulation.toml", 0.1, 0.4),
        ("paper-experiment.toml", 0.5, 2.0),
    ] {
        for law in [LawKind::Passivity, LawKind::Rhc] {
            for planner in [true, false] {
                let count = |d: f64| {
                    let sc = scenario(file, law, planner, d);
                    allocations(|| {
                        run(&sc, &mut |_| {}).unwrap();
                    })
                };
                let (a, b) = (count(short), count(long));
                // The record vector alone is one allocation: zero would mean no counting.
                assert!(a > 0, "the counter is not armed");
                assert_eq!(
                    a, b,
                    "{file} {law:?} planner {planner}: {a} allocations for {short} s, {b} for {long} s"
                );
            }
        }
    }
}
