//! Kernel proof (valid for any model: a failure here means the generated code is wrong, not
//! that a model changed). Every generated kernel reproduces CasADi's own evaluation at the
//! fixture points stored in the export. The Rust code evaluates the same tape in the same
//! operation order, so the results agree to rounding; only `libm` against the C library's
//! `pow`/`sqrt` may differ by an ulp per call. 1e-12 norm-wise relative error, with the
//! norm floored at 1 so that outputs near zero are compared absolutely, leaves room for
//! that amplified by a condition number of 1e3 while any wrong operation, index or constant
//! misses by far more.

use codegen::Export;
use pvfc_tests::{relative_error, workspace_root};

const TOLERANCE: f64 = 1e-12;

#[test]
fn every_kernel_matches_every_casadi_fixture() {
    let mut checked = 0;
    for model in pvfc_kernels::MODELS {
        let path = workspace_root()
            .join("generated/export")
            .join(format!("{}.json", model.name));
        let export = Export::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            export.functions.len(),
            model.kernels.len(),
            "{}: kernel count differs from the export",
            model.name
        );
        for kernel in model.kernels {
            let function = export.function(kernel.name).unwrap_or_else(|| {
                panic!("{}::{} missing from the export", model.name, kernel.name)
            });
            assert!(
                function.fixtures.len() >= 20,
                "{}::{} has only {} fixtures",
                model.name,
                kernel.name,
                function.fixtures.len()
            );
            for (k, fixture) in function.fixtures.iter().enumerate() {
                let inputs: Vec<Vec<f64>> = fixture
                    .inputs
                    .iter()
                    .map(|v| v.iter().map(|n| n.0).collect())
                    .collect();
                let expected: Vec<Vec<f64>> = fixture
                    .outputs
                    .iter()
                    .map(|v| v.iter().map(|n| n.0).collect())
                    .collect();
                // Start from NaN so that an element the kernel fails to write cannot pass.
                let mut outputs: Vec<Vec<f64>> =
                    expected.iter().map(|v| vec![f64::NAN; v.len()]).collect();
                let input_refs: Vec<&[f64]> = inputs.iter().map(Vec::as_slice).collect();
                let mut output_refs: Vec<&mut [f64]> =
                    outputs.iter_mut().map(Vec::as_mut_slice).collect();
                (kernel.eval)(&input_refs, &mut output_refs).unwrap();
                for ((got, want), arg) in outputs.iter().zip(&expected).zip(kernel.outputs) {
                    let err = relative_error(got, want, 1.0);
                    assert!(
                        err <= TOLERANCE,
                        "{}::{} output `{}` fixture {k}: relative error {err:e}\n got  {got:?}\n want {want:?}",
                        model.name,
                        kernel.name,
                        arg.name
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 20 * 20, "only {checked} fixture evaluations");
}

#[test]
fn kernel_table_rejects_wrong_argument_shapes() {
    let kernel = pvfc_kernels::lq::KERNELS
        .iter()
        .find(|k| k.name == "hx")
        .unwrap();
    let x = [0.0; 2];
    let short = [0.0; 1];
    let p = [1.0; 5];
    let mut hx = [0.0; 2];
    let err = (kernel.eval)(&[&x, &short, &x, &p[..4]], &mut [&mut hx]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "lq::hx: argument `p` needs 5 values, got 4"
    );
    let err = (kernel.eval)(&[&x, &short, &x], &mut [&mut hx]).unwrap_err();
    assert_eq!(err.to_string(), "lq::hx: expected 4 inputs, got 3");
}
