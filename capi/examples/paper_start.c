/*
 * The paper's simulation start through the C interface: the controller of Section 4
 * (T_f = 0.04 s, dt = 2 ms, the paper's weights) from g_ec 0.66 m and a quarter turn away
 * with an exact estimate, the loop closed by an Euler step of the model's own state
 * equation (pvfc_model_f), as in the README's Rust example.
 *
 * Prints one line per update, "u K T OPTIMALITY U0 .. U11", then "x X0 .. X13" for the state
 * after the run, every number with %.17g (which reads back to the same double), and ends
 * with a demonstration of the error convention. capi/tests/c_example.rs compiles it with
 * gcc against the static library and compares every number with the Rust controller's.
 *
 * Build by hand (from the repository root, after `cargo build --release -p pvfc-capi`):
 *   gcc -std=c99 -O2 -ffp-contract=off -Icapi/include capi/examples/paper_start.c \
 *       target/release/libpvfc_capi.a -lm -lpthread -ldl -o paper_start
 * (-ffp-contract=off keeps gcc from fusing the Euler step's multiply-add, which the Rust
 * side does not do, so that both compute the same bits.)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "pvfc.h"

/* Prints the failing call's status and message and ends the program. */
static void require(PvfcStatus status, const char *call) {
    if (status != PVFC_STATUS_OK) {
        fprintf(stderr, "%s: %s: %s\n", call, pvfc_status_name((int)status),
                pvfc_last_error_message());
        exit(1);
    }
}

int main(int argc, char **argv) {
    const double dt = 0.002;
    const int steps = argc > 1 ? atoi(argv[1]) : 1000;

    PvfcSettings settings;
    require(pvfc_settings_default(0.04, dt, &settings), "pvfc_settings_default");

    /* The paper's weights (Section 4). */
    const PvfcWeights weights = {
        .q_pc = 0.003,
        .q_rc = 0.001,
        .q_pe = 0.0003,
        .q_re = 0.0001,
        .r = {0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0},
        .rho = 1.0,
    };

    PvfcController *ctrl = NULL;
    require(pvfc_controller_new(&settings, &weights, &ctrl), "pvfc_controller_new");

    /* x = [p_ec, q_ec, p_ee, q_ee]: positions in m, unit quaternions scalar first. */
    const double c = sqrt(0.5);
    double x[PVFC_NX] = {0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0};
    double u[PVFC_NU];
    double dx[PVFC_NX];

    for (int k = 0; k < steps; k++) {
        const double t = (double)k * dt;
        PvfcSolverStatus status;
        require(pvfc_controller_update(ctrl, t, x, u, &status), "pvfc_controller_update");
        printf("u %d %.17g %.17g", k, t, status.optimality);
        for (int i = 0; i < PVFC_NU; i++) {
            printf(" %.17g", u[i]);
        }
        printf("\n");
        /* The plant: one Euler step of the model. A robot applies u instead. */
        require(pvfc_model_f(&weights, x, u, dx), "pvfc_model_f");
        for (int i = 0; i < PVFC_NX; i++) {
            x[i] += dt * dx[i];
        }
    }
    printf("x");
    for (int i = 0; i < PVFC_NX; i++) {
        printf(" %.17g", x[i]);
    }
    printf("\n");

    PvfcStartReport report;
    require(pvfc_controller_start_report(ctrl, &report), "pvfc_controller_start_report");
    printf("start cost %.17g residual %.17g minimum %d\n", report.cost, report.residual,
           (int)report.is_minimum);

    /* The error convention: a zero quaternion is refused, named, and leaves the controller
     * as it was, so the next update with a valid state goes on. */
    double bad[PVFC_NX];
    for (int i = 0; i < PVFC_NX; i++) {
        bad[i] = x[i];
    }
    bad[3] = bad[4] = bad[5] = bad[6] = 0.0;
    PvfcStatus refused = pvfc_controller_update(ctrl, steps * dt, bad, u, NULL);
    printf("error %s %s\n", pvfc_status_name((int)refused), pvfc_last_error_message());
    require(pvfc_controller_update(ctrl, steps * dt, x, u, NULL), "pvfc_controller_update");

    pvfc_controller_free(ctrl);

    /* Closed within 1 mm, as the README's Rust example asserts. */
    if (fabs(x[0]) >= 1e-3 || fabs(x[1]) >= 1e-3 || refused != PVFC_STATUS_INVALID_STATE) {
        fprintf(stderr, "the loop did not close, or the bad state was not refused\n");
        return 1;
    }
    return 0;
}
