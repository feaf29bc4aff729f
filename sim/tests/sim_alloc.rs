//! The simulator's loop allocates nothing per period: a run's allocations (set-up, the
//! record vector reserved once, the summary) must not grow with the number of periods.
//!
//! Counted with the allocator in `alloc_counter`.

use std::path::PathBuf;

use pvfc_sim::{LawKind, Overrides, Scenario, run};

use pvfc_tests::alloc_counter::allocations;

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
