/* A C program that misuses the interface as careless or hostile C does: NULL for every
 * pointer, zeroed and garbage settings structs, enum codes out of range, NaN, infinities
 * and huge values in every numeric field, counts that lie, calls after a failed update, a
 * reset then an earlier update, sizes past the workspace cap; for the loop, garbage and
 * zeroed cameras, poses and planner settings, odd values in each of their fields, images
 * and velocities, calls out of turn, and an executed motion that loses the estimate.
 * Every call must return the documented code (never PVFC_STATUS_PANIC) with a message that
 * names the function and, for a refused field or argument, that field and its value. Compiled and run by
 * c_hostile_program.rs with gcc's address and undefined-behaviour sanitizers; prints
 * "ok N" and exits 0, or names the first broken check and exits 1. */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pvfc.h"

static int checks;

static void fail(const char *what, const char *why) {
    fprintf(stderr, "FAILED: %s: %s (message: %s)\n", what, why, pvfc_last_error_message());
    exit(1);
}

/* `code` must be `want`; on failure the message must start with `function` and contain
 * each of the NULL-terminated `parts`. */
static void expect(const char *what, PvfcStatus code, PvfcStatus want, const char *function,
                   const char *const *parts) {
    checks++;
    if (code != want) {
        char why[160];
        snprintf(why, sizeof why, "%s, not %s", pvfc_status_name((int)code),
                 pvfc_status_name((int)want));
        fail(what, why);
    }
    if (code == PVFC_STATUS_OK) return;
    const char *m = pvfc_last_error_message();
    if (strncmp(m, function, strlen(function)) != 0) fail(what, "message does not name the function");
    if (strchr(m, '\n')) fail(what, "message of more than one line");
    for (; parts && *parts; parts++)
        if (!strstr(m, *parts)) fail(what, *parts);
}

#define PARTS(...) ((const char *const[]){__VA_ARGS__, NULL})
/* PVFC_NP as a string literal, so that the messages' counts follow the generated header. */
#define STRINGIFY_(x) #x
#define STRINGIFY(x) STRINGIFY_(x)

static const PvfcWeights W = {.q_pc = 0.003, .q_rc = 0.001, .q_pe = 0.0003, .q_re = 0.0001,
                              .r = {0.105, 0.105, 15, 15, 15, 0.105, 300, 300, 30, 30, 30, 300},
                              .rho = 1.0};
static const double X0[PVFC_NX] = {0.51, -0.42, 0, 0.7071067811865476, 0, 0, -0.7071067811865476,
                                   0, 0, 0, 1, 0, 0, 0};

static PvfcSettings defaults(void) {
    PvfcSettings s;
    if (pvfc_settings_default(0.04, 0.002, &s) != PVFC_STATUS_OK) fail("defaults", "refused");
    return s;
}

/* pvfc_controller_new must refuse `s` with INVALID_SETTINGS naming `field`, leaving NULL. */
static void refused(const char *what, const PvfcSettings *s, const char *field, const char *value) {
    PvfcController *c = (PvfcController *)&checks; /* not NULL: the call must write NULL */
    expect(what, pvfc_controller_new(s, &W, &c), PVFC_STATUS_INVALID_SETTINGS,
           "pvfc_controller_new: ", PARTS(field, value));
    if (c != NULL) fail(what, "*out not NULL after a refusal");
}

int main(void) {
    PvfcSettings s;
    PvfcController *c = NULL;
    double u[PVFC_NU], x[PVFC_NX], dx[PVFC_NX];
    PvfcSolverStatus st;

    /* Zeroed and garbage structs: refused by the first bad field, never read as UB. */
    memset(&s, 0, sizeof s);
    refused("zeroed settings", &s, "`n`", "= 0");
    memset(&s, 0xff, sizeof s);
    refused("0xff settings", &s, "`shooting`", "= 4294967295");
    memset(&s, 0xab, sizeof s);
    refused("0xab settings", &s, "`shooting`", "= 2880154539");

    /* Enum codes out of range, as C can store them. */
    s = defaults(); *(unsigned *)&s.jacobian_at = 2;
    refused("jacobian_at = 2", &s, "`jacobian_at` = 2", "PVFC_JACOBIAN_POINT_SHIFTED (1)");
    s = defaults(); *(unsigned *)&s.products = 99;
    refused("products = 99", &s, "`products` = 99", "PVFC_PRODUCTS_EXACT (1)");
    s = defaults(); *(unsigned *)&s.start = UINT32_MAX;
    refused("start = UINT32_MAX", &s, "`start` = 4294967295", "PVFC_START_METHOD_NEWTON (1)");

    /* NaN and infinities in every real field, negatives where refused. */
    static const struct { const char *name; size_t off; } reals[] = {
        {"`tf`", offsetof(PvfcSettings, tf)}, {"`alpha`", offsetof(PvfcSettings, alpha)},
        {"`dt`", offsetof(PvfcSettings, dt)}, {"`zeta`", offsetof(PvfcSettings, zeta)},
        {"`h`", offsetof(PvfcSettings, h)}, {"`gmres_rtol`", offsetof(PvfcSettings, gmres_rtol)},
        {"`init_tol`", offsetof(PvfcSettings, init_tol)},
        {"`divergence_bound`", offsetof(PvfcSettings, divergence_bound)}};
    for (size_t i = 0; i < sizeof reals / sizeof *reals; i++) {
        const double bad[] = {NAN, -INFINITY, -1.0};
        const char *shown[] = {"= NaN", "= -inf", "= -1"};
        for (size_t k = 0; k < 3; k++) {
            s = defaults();
            memcpy((char *)&s + reals[i].off, &bad[k], sizeof(double));
            refused(reals[i].name, &s, reals[i].name, shown[k]);
        }
        if (strcmp(reals[i].name, "`divergence_bound`") != 0) { /* INFINITY disables it */
            s = defaults();
            double inf = INFINITY;
            memcpy((char *)&s + reals[i].off, &inf, sizeof inf);
            refused(reals[i].name, &s, reals[i].name, "= inf");
        }
    }
    s = defaults(); s.gmres_rtol = DBL_MAX;
    refused("gmres_rtol = DBL_MAX", &s, "`gmres_rtol`", "= 1.7976931348623157e308");

    /* Counts: zero, and sizes past the workspace cap (or past what a size_t counts). */
    s = defaults(); s.init_max_iter = 0;
    refused("init_max_iter = 0", &s, "`init_max_iter`", "= 0");
    s = defaults(); s.kmax = 0;
    refused("kmax = 0", &s, "`kmax`", "= 0");
    s = defaults(); s.n = SIZE_MAX;
    refused("n = SIZE_MAX", &s, "`n` = 18446744073709551615", "the limit of 1073741824 bytes");
    s = defaults(); s.n = 1000000;
    refused("n = 1e6", &s, "`n` = 1000000", "the limit of 1073741824 bytes");
    s = defaults(); s.n = 2000; s.kmax = SIZE_MAX; s.init_kmax = SIZE_MAX;
    refused("kmax = init_kmax = SIZE_MAX", &s, "`init_kmax` = 18446744073709551615",
            "the limit of 1073741824 bytes");
    /* A huge Krylov dimension on a small horizon is capped at the unknowns, not refused. */
    s = defaults(); s.kmax = SIZE_MAX; s.init_kmax = SIZE_MAX;
    expect("kmax = SIZE_MAX, n = 10", pvfc_controller_new(&s, &W, &c), PVFC_STATUS_OK, "", NULL);
    expect("its first update", pvfc_controller_update(c, 0.0, X0, u, NULL), PVFC_STATUS_OK, "", NULL);
    pvfc_controller_free(c);

    /* Weights: NaN, infinite, negative, zero where > 0 is required. */
    PvfcWeights w = W; w.q_rc = -1.0;
    s = defaults();
    expect("q_rc = -1", pvfc_controller_new(&s, &w, &c), PVFC_STATUS_INVALID_WEIGHTS,
           "pvfc_controller_new: ", PARTS("`q_rc`", "= -1"));
    w = W; w.r[11] = 0.0;
    expect("r[11] = 0", pvfc_controller_new(&s, &w, &c), PVFC_STATUS_INVALID_WEIGHTS,
           "pvfc_controller_new: ", PARTS("`r[11]`", "= 0"));

    /* NULL for every pointer of a constructor. */
    expect("settings NULL", pvfc_controller_new(NULL, &W, &c), PVFC_STATUS_NULL_POINTER,
           "pvfc_controller_new: ", PARTS("`settings`"));
    expect("weights NULL", pvfc_controller_new(&s, NULL, &c), PVFC_STATUS_NULL_POINTER,
           "pvfc_controller_new: ", PARTS("`weights`"));
    expect("out NULL", pvfc_controller_new(&s, &W, NULL), PVFC_STATUS_NULL_POINTER,
           "pvfc_controller_new: ", PARTS("`out`"));
    expect("model NULL", pvfc_controller_new_model(NULL, &s, &W.q_pc, PVFC_NP, &c),
           PVFC_STATUS_NULL_POINTER, "pvfc_controller_new_model: ", PARTS("`model`"));

    /* Lengths that lie: refused by the count before the array is read (the array here is
     * PVFC_NP doubles; SIZE_MAX would be read far past it). */
    const double *p = &W.q_pc;
    expect("n_params = SIZE_MAX", pvfc_controller_new_model("visual_servo", &s, p, SIZE_MAX, &c),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_controller_new_model: ",
           PARTS("18446744073709551615", STRINGIFY(PVFC_NP)));
    expect("n_params = 0", pvfc_controller_new_model("visual_servo", &s, p, 0, &c),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_controller_new_model: ", PARTS("0 values"));
    const char *name = NULL;
    expect("model index SIZE_MAX", pvfc_model_name(SIZE_MAX, &name), PVFC_STATUS_INVALID_ARGUMENT,
           "pvfc_model_name: ", PARTS("`index` = 18446744073709551615"));
    if (name != NULL) fail("model index SIZE_MAX", "*out written");
    expect("parameter index", pvfc_model_parameter_name("visual_servo", PVFC_NP, &name),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_model_parameter_name: ", PARTS("`index` = " STRINGIFY(PVFC_NP)));
    expect("unknown model", pvfc_model_parameter_count("visual_servo\n", &(size_t){0}),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_model_parameter_count: ", PARTS("\\n", "visual_servo"));

    /* A controller, then hostile updates. */
    s = defaults();
    s.divergence_bound = 0.01;
    expect("new", pvfc_controller_new(&s, &W, &c), PVFC_STATUS_OK, "", NULL);
    double params[PVFC_NP];
    expect("params SIZE_MAX", pvfc_controller_params(c, params, SIZE_MAX),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_controller_params: ", PARTS("18446744073709551615"));
    expect("set_params SIZE_MAX", pvfc_controller_set_params(c, params, SIZE_MAX),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_controller_set_params: ", PARTS("18446744073709551615"));
    expect("extra state SIZE_MAX", pvfc_controller_extra_state(c, params, SIZE_MAX),
           PVFC_STATUS_INVALID_ARGUMENT, "pvfc_controller_extra_state: ",
           PARTS("`n` = 18446744073709551615"));
    PvfcStartReport r;
    expect("start report before any", pvfc_controller_start_report(c, &r), PVFC_STATUS_UNAVAILABLE,
           "pvfc_controller_start_report: ", NULL);
    const double times[] = {NAN, INFINITY, -INFINITY};
    const char *shown_t[] = {"`t` = NaN", "`t` = inf", "`t` = -inf"};
    for (int i = 0; i < 3; i++)
        expect("bad time", pvfc_controller_update(c, times[i], X0, u, &st), PVFC_STATUS_INVALID_TIME,
               "pvfc_controller_update: ", PARTS(shown_t[i]));
    expect("x NULL", pvfc_controller_update(c, 0.0, NULL, u, &st), PVFC_STATUS_NULL_POINTER,
           "pvfc_controller_update: ", PARTS("`x`"));
    expect("u NULL", pvfc_controller_update(c, 0.0, X0, NULL, &st), PVFC_STATUS_NULL_POINTER,
           "pvfc_controller_update: ", PARTS("`u`"));
    expect("ctrl NULL", pvfc_controller_update(NULL, 0.0, X0, u, &st), PVFC_STATUS_NULL_POINTER,
           "pvfc_controller_update: ", PARTS("`ctrl`"));
    expect("first update", pvfc_controller_update(c, 0.0, X0, u, &st), PVFC_STATUS_OK, "", NULL);
    double good[PVFC_NU];
    memcpy(good, u, sizeof u);
    for (int k = 0; k < PVFC_NX; k++) {
        memcpy(x, X0, sizeof x);
        x[k] = NAN;
        expect("NaN state", pvfc_controller_update(c, 0.002, x, u, &st), PVFC_STATUS_INVALID_STATE,
               "pvfc_controller_update: ", PARTS("= NaN is not finite"));
        for (int i = 0; i < PVFC_NU; i++)
            if (u[i] != 0.0) fail("NaN state", "u not zeroed on failure");
    }
    memcpy(x, X0, sizeof x);
    x[3] = x[4] = x[5] = x[6] = 0.0;
    expect("zero quaternion", pvfc_controller_update(c, 0.002, x, u, &st), PVFC_STATUS_INVALID_STATE,
           "pvfc_controller_update: ", PARTS("q_ec", "norm 0"));
    x[3] = 1e300;
    expect("huge quaternion", pvfc_controller_update(c, 0.002, x, u, &st), PVFC_STATUS_INVALID_STATE,
           "pvfc_controller_update: ", PARTS("q_ec", "1e300"));
    expect("back in time", pvfc_controller_update(c, -1.0, X0, u, &st),
           PVFC_STATUS_TIME_WENT_BACKWARDS, "pvfc_controller_update: ", PARTS("t = -1", "t = 0"));
    /* The refusals left it running: the input is still the first update's. */
    expect("input", pvfc_controller_input(c, u), PVFC_STATUS_OK, "", NULL);
    if (memcmp(u, good, sizeof u) != 0) fail("input", "changed by refused updates");

    /* A jump of the state diverges; then every update needs a reset. */
    memcpy(x, X0, sizeof x);
    x[0] = -0.8; x[1] = 0.9; x[2] = 0.4;
    expect("jump", pvfc_controller_update(c, 0.002, x, u, &st), PVFC_STATUS_DIVERGED,
           "pvfc_controller_update: ", PARTS("diverged", "t = 0.002"));
    expect("after failure", pvfc_controller_update(c, 0.004, X0, u, &st), PVFC_STATUS_NEEDS_RESET,
           "pvfc_controller_update: ", PARTS("reset"));
    expect("input after failure", pvfc_controller_input(c, u), PVFC_STATUS_OK, "", NULL);
    if (memcmp(u, good, sizeof u) != 0) fail("input after failure", "not the last good input");
    expect("weights while failed", pvfc_controller_set_weights(c, &W), PVFC_STATUS_OK, "", NULL);
    /* Reset, then an update earlier than any before: a fresh start. */
    expect("reset", pvfc_controller_reset(c), PVFC_STATUS_OK, "", NULL);
    expect("input after reset", pvfc_controller_input(c, u), PVFC_STATUS_OK, "", NULL);
    for (int i = 0; i < PVFC_NU; i++)
        if (u[i] != 0.0) fail("input after reset", "not zero");
    expect("update after reset", pvfc_controller_update(c, -5.0, X0, u, &st), PVFC_STATUS_OK, "", NULL);
    for (int i = 0; i < PVFC_NU; i++) /* the same start, up to rounding in other times */
        if (!(fabs(u[i] - good[i]) <= 1e-9 * (1.0 + fabs(good[i]))))
            fail("update after reset", "not the fresh start's input");
    /* x and u may overlap. */
    double both[PVFC_NX];
    memcpy(both, X0, sizeof both);
    PvfcStatus q = pvfc_controller_update(c, -4.998, both, both, &st);
    if (q == PVFC_STATUS_PANIC) fail("overlap", "panic");
    pvfc_controller_free(c);
    pvfc_controller_free(NULL);

    /* The model's f: huge but finite values whose derivative overflows are refused. */
    memcpy(x, X0, sizeof x);
    for (int i = 0; i < PVFC_NU; i++) u[i] = DBL_MAX;
    memset(dx, 0, sizeof dx);
    expect("f overflow", pvfc_model_f(&W, x, u, dx), PVFC_STATUS_INVALID_ARGUMENT, "pvfc_model_f: ",
           PARTS("not finite", "u_c[0] = 1.7976931348623157e308"));
    for (int i = 0; i < PVFC_NX; i++)
        if (dx[i] != 0.0) fail("f overflow", "dx written");
    u[5] = INFINITY;
    expect("f inf input", pvfc_model_f(&W, x, u, dx), PVFC_STATUS_INVALID_ARGUMENT, "pvfc_model_f: ",
           PARTS("u_c[5] = inf"));
    expect("f NULL dx", pvfc_model_f(&W, x, u, NULL), PVFC_STATUS_NULL_POINTER, "pvfc_model_f: ",
           PARTS("`dx`"));

    /* The loop: garbage, zeroed, NaN, infinite and huge cameras, poses, planner settings,
     * images and velocities; calls out of turn. */
    {
        const PvfcCamera cam = {
            .point_count = 4,
            .points = {{0.05, 0.05, 0.0}, {-0.05, 0.05, 0.0}, {-0.05, -0.05, 0.0},
                       {0.05, -0.05, 0.05}},
            .lx = 1000.0, .ly = 1000.0,
            .fov = {.x_min = -240.0, .x_max = 240.0, .y_min = -320.0, .y_max = 320.0}};
        const PvfcPose start = {.rotation = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}},
                                .position = {0.2, 0.2, -1.35}};
        const PvfcPose goal = {.rotation = {{0, -1, 0}, {1, 0, 0}, {0, 0, 1}},
                               .position = {-0.22, -0.31, -1.35}};
        PvfcPlannerSettings plan;
        expect("planner defaults", pvfc_planner_settings_default(&plan), PVFC_STATUS_OK, "", NULL);
        expect("planner defaults NULL", pvfc_planner_settings_default(NULL),
               PVFC_STATUS_NULL_POINTER, "pvfc_planner_settings_default: ", PARTS("`out`"));
        PvfcSettings s = defaults();
        PvfcController *ctrl = NULL;
        expect("loop controller", pvfc_controller_new(&s, &W, &ctrl), PVFC_STATUS_OK, "", NULL);
        PvfcLoop *lp = (PvfcLoop *)&checks; /* garbage, to be overwritten with NULL */

        PvfcCamera bad;
        memset(&bad, 0xff, sizeof bad);
        expect("garbage camera", pvfc_loop_new(&bad, &start, &goal, &plan, ctrl, &lp),
               PVFC_STATUS_INVALID_CAMERA, "pvfc_loop_new: ", PARTS("points given"));
        if (lp != NULL) fail("garbage camera", "out not NULL");
        memset(&bad, 0, sizeof bad);
        expect("zero camera", pvfc_loop_new(&bad, &start, &goal, &plan, ctrl, &lp),
               PVFC_STATUS_INVALID_CAMERA, "pvfc_loop_new: ", PARTS("0 points given"));
        const double odd[3] = {NAN, INFINITY, -DBL_MAX};
        for (int v = 0; v < 3; v++) {
            /* Every double of the camera after its count, in turn. */
            double *fields = (double *)((char *)&bad + offsetof(PvfcCamera, points));
            const size_t n = (sizeof bad - offsetof(PvfcCamera, points)) / sizeof(double);
            for (size_t i = 0; i < n; i++) {
                bad = cam;
                fields[i] = odd[v];
                PvfcStatus code = pvfc_loop_new(&bad, &start, &goal, &plan, ctrl, &lp);
                checks++;
                /* A point past the count is not read; an odd value elsewhere is refused. */
                if (i >= 3 * 4 && i < 3 * PVFC_MAX_POINTS) {
                    if (code != PVFC_STATUS_OK) fail("unread point", pvfc_status_name((int)code));
                    /* The loop took the controller: take it back by freeing the loop. */
                    pvfc_loop_free(lp);
                    expect("loop controller again", pvfc_controller_new(&s, &W, &ctrl),
                           PVFC_STATUS_OK, "", NULL);
                } else if (code != PVFC_STATUS_INVALID_CAMERA && code != PVFC_STATUS_INVALID_POSE) {
                    fail("odd camera value", pvfc_status_name((int)code));
                }
            }
        }
        PvfcPose pose;
        PvfcPoseDistance distance;
        for (int v = 0; v < 2; v++)
            for (size_t i = 0; i < 12; i++) {
                pose = start;
                ((double *)&pose)[i] = odd[v];
                expect("odd g_bar0", pvfc_loop_new(&cam, &pose, &goal, NULL, ctrl, &lp),
                       PVFC_STATUS_INVALID_POSE, "pvfc_loop_new: ", PARTS("`g_bar0`", "not finite"));
                expect("odd goal", pvfc_loop_new(&cam, &start, &pose, &plan, ctrl, &lp),
                       PVFC_STATUS_INVALID_POSE, "pvfc_loop_new: ",
                       PARTS("`g_cd_final`", "not finite"));
            }
        for (size_t i = 0; i < 9; i++) { /* a huge entry of the rotation is no rotation */
            pose = start;
            ((double *)&pose)[i] = -DBL_MAX;
            expect("huge rotation", pvfc_loop_new(&cam, &pose, &goal, &plan, ctrl, &lp),
                   PVFC_STATUS_INVALID_POSE, "pvfc_loop_new: ", PARTS("`g_bar0`", "not a rotation"));
        }
        /* A goal of finite but absurd depth images every point at the centre of the view. */
        pose = goal;
        pose.position[2] = -DBL_MAX;
        {
            expect("far goal", pvfc_loop_new(&cam, &start, &pose, &plan, ctrl, &lp),
                   PVFC_STATUS_OK, "", NULL);
            double f0[8];
            PvfcLoopOutput o;
            expect("far goal image", pvfc_camera_project(&cam, &start, f0, 8), PVFC_STATUS_OK, "",
                   NULL);
            for (int k = 0; k < 3; k++) {
                PvfcStatus code = pvfc_loop_step(lp, 0.002 * k, f0, 8, &o);
                checks++;
                if (code == PVFC_STATUS_PANIC) fail("far goal step", "panic");
            }
            pvfc_loop_free(lp);
            expect("loop controller again", pvfc_controller_new(&s, &W, &ctrl), PVFC_STATUS_OK,
                   "", NULL);
        }
        memset(&pose, 0, sizeof pose);
        expect("zero pose", pvfc_loop_new(&cam, &start, &pose, NULL, ctrl, &lp),
               PVFC_STATUS_INVALID_POSE, "pvfc_loop_new: ", PARTS("`g_cd_final`", "not a rotation"));
        PvfcPlannerSettings bad_plan;
        memset(&bad_plan, 0xff, sizeof bad_plan);
        expect("garbage planner", pvfc_loop_new(&cam, &start, &goal, &bad_plan, ctrl, &lp),
               PVFC_STATUS_INVALID_PLANNER_SETTINGS, "pvfc_loop_new: ",
               PARTS("`ks_count` = 18446744073709551615"));
        bad_plan.ks_count = 0;
        expect("garbage mode", pvfc_loop_new(&cam, &start, &goal, &bad_plan, ctrl, &lp),
               PVFC_STATUS_INVALID_PLANNER_SETTINGS, "pvfc_loop_new: ",
               PARTS("invalid planner setting `mode`"));
        memset(&bad_plan, 0, sizeof bad_plan);
        expect("zero planner", pvfc_loop_new(&cam, &start, &goal, &bad_plan, ctrl, &lp),
               PVFC_STATUS_INVALID_PLANNER_SETTINGS, "pvfc_loop_new: ", PARTS("k_cd"));
        expect("NULL out", pvfc_loop_new(&cam, &start, &goal, &plan, ctrl, NULL),
               PVFC_STATUS_NULL_POINTER, "pvfc_loop_new: ", PARTS("`out`"));
        /* The controller survived every refusal: a loop takes it now. */
        expect("loop", pvfc_loop_new(&cam, &start, &goal, &plan, ctrl, &lp), PVFC_STATUS_OK, "",
               NULL);
        double f[8], v6[6] = {0};
        PvfcLoopOutput out;
        expect("project", pvfc_camera_project(&cam, &start, f, 8), PVFC_STATUS_OK, "", NULL);
        expect("project NULL", pvfc_camera_project(&cam, &start, NULL, 8), PVFC_STATUS_NULL_POINTER,
               "pvfc_camera_project: ", PARTS("`features`"));
        expect("commit first", pvfc_loop_commit(lp, v6), PVFC_STATUS_OUT_OF_ORDER,
               "pvfc_loop_commit: ", PARTS("commit()"));
        expect("lying count", pvfc_loop_command(lp, 0.0, f, 7, &out), PVFC_STATUS_INVALID_ARGUMENT,
               "pvfc_loop_command: ", PARTS("`n` = 7"));
        expect("huge count", pvfc_loop_command(lp, 0.0, f, SIZE_MAX, &out),
               PVFC_STATUS_INVALID_ARGUMENT, "pvfc_loop_command: ", PARTS("`n`"));
        expect("NULL loop", pvfc_loop_command(NULL, 0.0, f, 8, &out), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_command: ", PARTS("`lp`"));
        expect("NULL out", pvfc_loop_command(lp, 0.0, f, 8, NULL), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_command: ", PARTS("`out`"));
        const double odd_f[4] = {NAN, INFINITY, DBL_MAX, 1e300};
        for (int v = 0; v < 4; v++)
            for (int i = 0; i < 8; i++) {
                double g[8];
                memcpy(g, f, sizeof g);
                g[i] = odd_f[v];
                PvfcStatus code = pvfc_loop_command(lp, 0.0, g, 8, &out);
                checks++;
                if (code == PVFC_STATUS_PANIC || code == PVFC_STATUS_OK)
                    fail("odd feature", pvfc_status_name((int)code));
                if (out.v_wc[0] != 0.0 || out.v_wc[5] != 0.0) fail("odd feature", "no stop");
                /* A finite but absurd image may reach the solver and fail it. */
                pvfc_controller_reset(pvfc_loop_controller(lp));
            }
        expect("command", pvfc_loop_command(lp, 0.0, f, 8, &out), PVFC_STATUS_OK, "", NULL);
        expect("command twice", pvfc_loop_command(lp, 0.0, f, 8, &out), PVFC_STATUS_OUT_OF_ORDER,
               "pvfc_loop_command: ", PARTS("commit()"));
        for (int v = 0; v < 2; v++)
            for (int i = 0; i < 6; i++) {
                memcpy(v6, out.v_wc, sizeof v6);
                v6[i] = odd[v];
                expect("odd velocity", pvfc_loop_commit(lp, v6), PVFC_STATUS_INVALID_ARGUMENT,
                       "pvfc_loop_commit: ", PARTS("V_wc[", "is not finite"));
            }
        expect("commit", pvfc_loop_commit(lp, out.v_wc), PVFC_STATUS_OK, "", NULL);
        expect("commit NULL", pvfc_loop_commit(lp, NULL), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_commit: ", PARTS("`v_wc`"));
        expect("estimate NULL", pvfc_loop_estimate(lp, NULL), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_estimate: ", PARTS("`out`"));
        expect("goal distance NULL", pvfc_loop_goal_distance(lp, NULL), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_goal_distance: ", PARTS("`out`"));
        expect("goal distance of NULL", pvfc_loop_goal_distance(NULL, &distance),
               PVFC_STATUS_NULL_POINTER, "pvfc_loop_goal_distance: ", PARTS("`lp`"));
        expect("reference NULL", pvfc_loop_reference(NULL, &pose), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_reference: ", PARTS("`lp`"));
        expect("step NaN time", pvfc_loop_step(lp, NAN, f, 8, &out), PVFC_STATUS_INVALID_TIME,
               "pvfc_loop_step: ", PARTS("NaN"));
        /* A finite but absurd executed velocity leaves an estimate with no image; a new
         * estimate repairs it. */
        expect("command before huge commit", pvfc_loop_command(lp, 0.004, f, 8, &out),
               PVFC_STATUS_OK, "", NULL);
        for (int i = 0; i < 6; i++) v6[i] = -DBL_MAX;
        expect("huge commit", pvfc_loop_commit(lp, v6), PVFC_STATUS_OK, "", NULL);
        PvfcStatus lost = pvfc_loop_command(lp, 0.006, f, 8, &out);
        checks++;
        if (lost != PVFC_STATUS_OBSERVER_FAILED) fail("lost estimate", pvfc_status_name((int)lost));
        pose = start;
        pose.position[0] = NAN;
        expect("set NaN estimate", pvfc_loop_set_estimate(lp, &pose), PVFC_STATUS_INVALID_POSE,
               "pvfc_loop_set_estimate: ", PARTS("`g_bar`", "not finite"));
        expect("set estimate", pvfc_loop_set_estimate(lp, &start), PVFC_STATUS_OK, "", NULL);
        expect("command after repair", pvfc_loop_command(lp, 0.006, f, 8, &out), PVFC_STATUS_OK,
               "", NULL);
        expect("set estimate while pending", pvfc_loop_set_estimate(lp, &start),
               PVFC_STATUS_OUT_OF_ORDER, "pvfc_loop_set_estimate: ", PARTS("commit"));
        expect("set goal while pending", pvfc_loop_set_goal(lp, &start),
               PVFC_STATUS_OUT_OF_ORDER, "pvfc_loop_set_goal: ", PARTS("commit"));
        expect("commit before goals", pvfc_loop_commit(lp, out.v_wc), PVFC_STATUS_OK, "", NULL);
        expect("set goal NULL", pvfc_loop_set_goal(lp, NULL), PVFC_STATUS_NULL_POINTER,
               "pvfc_loop_set_goal: ", PARTS("`goal`"));
        /* Odd values in every field of a goal: refused by name, never a panic. */
        const double odd_goal[3] = {NAN, INFINITY, DBL_MAX};
        for (int v = 0; v < 3; v++)
            for (int i = 0; i < 12; i++) {
                PvfcPose g = start;
                if (i < 9) g.rotation[i / 3][i % 3] = odd_goal[v];
                else g.position[i - 9] = odd_goal[v];
                PvfcStatus code = pvfc_loop_set_goal(lp, &g);
                checks++;
                if (code != PVFC_STATUS_INVALID_POSE) fail("odd goal", pvfc_status_name((int)code));
            }
        expect("set goal", pvfc_loop_set_goal(lp, &start), PVFC_STATUS_OK, "", NULL);
        expect("command after goal", pvfc_loop_command(lp, 0.008, f, 8, &out), PVFC_STATUS_OK,
               "", NULL);
        if (pvfc_loop_controller(NULL) != NULL) fail("controller of NULL", "not NULL");
        pvfc_loop_free(lp);
        pvfc_loop_free(NULL);
    }

    /* Codes that are none. */
    if (strcmp(pvfc_status_name(-1), "PVFC_STATUS_UNKNOWN") != 0 ||
        strcmp(pvfc_status_name(PVFC_STATUS_OBSERVER_FAILED + 1), "PVFC_STATUS_UNKNOWN") != 0)
        fail("status name", "not PVFC_STATUS_UNKNOWN");
    printf("ok %d\n", checks);
    return 0;
}
