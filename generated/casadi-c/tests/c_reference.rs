//! CasADi's C code, compiled here, against the same fixtures and against the generated Rust.
//! Both evaluate the same tape in the same order; the C side calls the C library's `pow` and
//! `sqrt` where the Rust side calls `libm`, so they agree to rounding (see the tolerance
//! argument in `tests/kernel_proof_casadi_fixtures.rs`).

use pvfc_tests::{relative_error, workspace_root};

#[test]
fn work_sizes_are_zero() {
    for (name, query) in casadi_c_kernels::WORK_SIZES {
        assert_eq!(
            casadi_c_kernels::work_sizes(*query),
            (0, 0),
            "{name} needs work vectors; the bindings pass none"
        );
    }
}

#[test]
fn c_kernels_match_fixtures_and_generated_rust() {
    let mut checked = 0;
    for (c_model, rust_model) in casadi_c_kernels::MODELS.iter().zip(pvfc_kernels::MODELS) {
        assert_eq!(c_model.name, rust_model.name);
        let export = codegen::Export::load(
            &workspace_root().join(format!("generated/export/{}.json", c_model.name)),
        )
        .unwrap();
        for (c, rust) in c_model.kernels.iter().zip(rust_model.kernels) {
            let fixtures = &export.function(c.name).unwrap().fixtures;
            for fixture in fixtures {
                let inputs: Vec<Vec<f64>> = fixture
                    .inputs
                    .iter()
                    .map(|v| v.iter().map(|n| n.0).collect())
                    .collect();
                let refs: Vec<&[f64]> = inputs.iter().map(Vec::as_slice).collect();
                let eval = |k: &pvfc_kernels::Kernel| {
                    let mut outs: Vec<Vec<f64>> =
                        k.outputs.iter().map(|a| vec![f64::NAN; a.len()]).collect();
                    let mut out_refs: Vec<&mut [f64]> =
                        outs.iter_mut().map(Vec::as_mut_slice).collect();
                    (k.eval)(&refs, &mut out_refs).unwrap();
                    outs
                };
                let (c_out, rust_out) = (eval(c), eval(rust));
                for ((a, b), want) in c_out.iter().zip(&rust_out).zip(&fixture.outputs) {
                    let want: Vec<f64> = want.iter().map(|n| n.0).collect();
                    assert!(
                        relative_error(a, &want, 1.0) <= 1e-12,
                        "{}::{}: C vs CasADi",
                        c_model.name,
                        c.name
                    );
                    assert!(
                        relative_error(a, b, 1.0) <= 1e-12,
                        "{}::{}: C vs Rust",
                        c_model.name,
                        c.name
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 400, "{checked}");
}
