/*
 * A controller on a model chosen by name: the depth model `visual_servo_depth`, whose cost
 * adds q_dz times the squared depth of the control error to the paper's, from a start 25 cm
 * deeper than the paper's, with q_dz = 50. The parameters are filled by name, so the
 * program keeps working when a derivation reorders parameters: the paper's weights for the
 * names they share, q_dz for the new one, and for any other name its default from the
 * derivation (pvfc_model_parameter_default). So a parameter a derivation adds with a
 * default needs no edit here; one without a default needs its value in parameter(), and
 * until then the program ends with "no value for the parameter NAME".
 *
 * Prints the models the library offers ("model NAME"), then, as paper_start.c does, one
 * line per update "u K T OPTIMALITY U0 .. U11", the state after the run "x X0 .. X13", the
 * start's "start cost .. residual .. minimum ..", and the refusal of the paper's weights
 * struct on this controller ("error ..."). capi/tests/c_example.rs compiles it with gcc and
 * compares every number with the Rust library's controller on the same model.
 *
 * Build by hand as paper_start.c (see there), with model_choice.c in its place.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pvfc.h"

/* Prints the failing call's status and message and ends the program. */
static void require(PvfcStatus status, const char *call) {
    if (status != PVFC_STATUS_OK) {
        fprintf(stderr, "%s: %s: %s\n", call, pvfc_status_name((int)status),
                pvfc_last_error_message());
        exit(1);
    }
}

/* The value of the parameter `index`, named `name`, of `model`: the paper's weights
 * (Section 4), q_dz, and otherwise the model's default. */
static double parameter(const char *model, size_t index, const char *name) {
    static const double r[12] = {0.105, 0.105, 15.0, 15.0, 15.0, 0.105,
                                 300.0, 300.0, 30.0, 30.0, 30.0, 300.0};
    int k;
    if (strcmp(name, "q_pc") == 0) return 0.003;
    if (strcmp(name, "q_rc") == 0) return 0.001;
    if (strcmp(name, "q_pe") == 0) return 0.0003;
    if (strcmp(name, "q_re") == 0) return 0.0001;
    if (strcmp(name, "rho") == 0) return 1.0;
    if (strcmp(name, "q_dz") == 0) return 50.0;
    if (sscanf(name, "r[%d]", &k) == 1 && k >= 0 && k < 12) return r[k];
    double value;
    if (pvfc_model_parameter_default(model, index, &value) == PVFC_STATUS_OK) return value;
    fprintf(stderr, "no value for the parameter %s\n", name);
    exit(1);
}

int main(void) {
    const char *const model = "visual_servo_depth";
    const double dt = 0.002;
    const int steps = 300;

    for (size_t i = 0; i < pvfc_model_count(); i++) {
        const char *name = NULL;
        require(pvfc_model_name(i, &name), "pvfc_model_name");
        printf("model %s\n", name);
    }

    size_t n = 0;
    require(pvfc_model_parameter_count(model, &n), "pvfc_model_parameter_count");
    double *params = malloc(n * sizeof *params);
    if (params == NULL) {
        return 1;
    }
    for (size_t i = 0; i < n; i++) {
        const char *name = NULL;
        require(pvfc_model_parameter_name(model, i, &name), "pvfc_model_parameter_name");
        params[i] = parameter(model, i, name);
    }

    PvfcSettings settings;
    require(pvfc_settings_default(0.04, dt, &settings), "pvfc_settings_default");
    PvfcController *ctrl = NULL;
    require(pvfc_controller_new_model(model, &settings, params, n, &ctrl),
            "pvfc_controller_new_model");
    free(params);

    const double c = sqrt(0.5);
    double x[PVFC_NX] = {0.51, -0.42, 0.25, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0};
    double u[PVFC_NU];
    double dx[PVFC_NX];
    /* The models share the state equation, which reads no weight: the paper's struct is
     * enough for pvfc_model_f. */
    PvfcWeights unused = {0};

    for (int k = 0; k < steps; k++) {
        const double t = (double)k * dt;
        PvfcSolverStatus status;
        require(pvfc_controller_update(ctrl, t, x, u, &status), "pvfc_controller_update");
        printf("u %d %.17g %.17g", k, t, status.optimality);
        for (int i = 0; i < PVFC_NU; i++) {
            printf(" %.17g", u[i]);
        }
        printf("\n");
        require(pvfc_model_f(&unused, x, u, dx), "pvfc_model_f");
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

    /* The paper's weights struct does not fit this model: refused, named, nothing changed. */
    PvfcStatus refused = pvfc_controller_set_weights(ctrl, &unused);
    printf("error %s %s\n", pvfc_status_name((int)refused), pvfc_last_error_message());

    pvfc_controller_free(ctrl);
    return refused == PVFC_STATUS_INVALID_ARGUMENT ? 0 : 1;
}
