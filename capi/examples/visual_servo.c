/*
 * Visual servoing through the C interface, the whole loop: the paper's simulation (Section
 * 4), a camera 52 cm and a quarter turn from where it should see the target, with the
 * navigation-function planner keeping every feature in view. The library does everything
 * between the image and the camera velocity (observer, planner, C/GMRES, eq. (16)); this
 * program plays the robot and the camera: it moves the camera by the commanded velocity
 * for each period and takes the next image with pvfc_camera_project.
 *
 * Prints "v0 V0 .. V5" (the first period's camera velocity), then "final P THETA MARGIN
 * PLAN": the distance in m and the angle in rad between the camera's last relative pose
 * and the (last) goal, the smallest distance in px of a feature to the edge of the view over the
 * run, and the plan's status. Numbers with %.17g. capi/tests/c_example.rs compiles it with
 * gcc against the static library and compares them with the Rust library's loop.
 *
 * Build by hand (from the repository root, after `cargo build --release -p pvfc-capi`):
 *   gcc -std=c99 -O2 -Icapi/include capi/examples/visual_servo.c \
 *       target/release/libpvfc_capi.a -lm -lpthread -ldl -o visual_servo
 * Run with the argument `constant` for the constant target (no planner), which lets
 * features leave the view on this start: ./visual_servo constant
 * With the argument `tour`, the loop is given a second goal once the first is reached:
 * once pvfc_loop_goal_distance (the loop's estimate against its goal) is within 1 mm and
 * 0.1 degree, pvfc_loop_set_goal makes a new plan from where the reference stands. The
 * run takes 3 s in all; "switch" prints the period of the move and "final" is then against
 * the second goal.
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

/* c = a b for 3x3 matrices (not const: ISO C before C23 does not convert double (*)[3] to
 * const double (*)[3]). */
static void matmul(double a[3][3], double b[3][3], double c[3][3]) {
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
}

/*
 * The camera moved by its body velocity v = (v, w) held for dt, with the target static:
 * g_co <- exp(-V^ dt) g_co. exp of the twist xi = -V dt by Rodrigues' formula for the
 * rotation and the left Jacobian of SO(3) for the translation.
 */
static void move_camera(PvfcPose *g, const double v[6], double dt) {
    double u[3], w[3];
    for (int i = 0; i < 3; i++) {
        u[i] = -v[i] * dt;
        w[i] = -v[i + 3] * dt;
    }
    const double th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    /* a = sin(th)/th, b = (1 - cos th)/th^2, c = (th - sin th)/th^3, by series near 0. */
    double a, b, c;
    if (th < 1e-4) {
        a = 1.0 - th * th / 6.0;
        b = 0.5 - th * th / 24.0;
        c = 1.0 / 6.0 - th * th / 120.0;
    } else {
        a = sin(th) / th;
        b = (1.0 - cos(th)) / (th * th);
        c = (th - sin(th)) / (th * th * th);
    }
    double k[3][3] = {{0.0, -w[2], w[1]}, {w[2], 0.0, -w[0]}, {-w[1], w[0], 0.0}};
    double k2[3][3], r[3][3], jl[3][3];
    matmul(k, k, k2);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            const double id = i == j ? 1.0 : 0.0;
            r[i][j] = id + a * k[i][j] + b * k2[i][j];
            jl[i][j] = id + b * k[i][j] + c * k2[i][j];
        }
    /* exp(xi) g = (R R_g, R p_g + J u). */
    double rg[3][3], p[3];
    matmul(r, g->rotation, rg);
    for (int i = 0; i < 3; i++)
        p[i] = r[i][0] * g->position[0] + r[i][1] * g->position[1] + r[i][2] * g->position[2] +
               jl[i][0] * u[0] + jl[i][1] * u[1] + jl[i][2] * u[2];
    memcpy(g->rotation, rg, sizeof rg);
    memcpy(g->position, p, sizeof p);
}

/* The smallest distance of a feature to the edge of the view, in px. */
static double margin(const PvfcFov *fov, const double *f, int points) {
    double m = INFINITY;
    for (int i = 0; i < points; i++) {
        const double d[4] = {f[2 * i] - fov->x_min, fov->x_max - f[2 * i],
                             f[2 * i + 1] - fov->y_min, fov->y_max - f[2 * i + 1]};
        for (int j = 0; j < 4; j++)
            m = d[j] < m ? d[j] : m;
    }
    return m;
}

int main(int argc, char **argv) {
    const double dt = 0.002;
    const int leg = 750; /* the paper's 1.5 s */
    const int planned = !(argc > 1 && strcmp(argv[1], "constant") == 0);
    const int tour = argc > 1 && strcmp(argv[1], "tour") == 0;
    const int steps = tour ? 2 * leg : leg;
    /* A tour moves on once the loop's estimate is this close to the goal. */
    const PvfcPoseDistance reached = {.position = 1e-3, .rotation = 0.1 * 3.14159265358979323846 / 180.0};
    int switched = -1;

    /* The controller of Section 4: T_f = 0.04 s, dt = 2 ms, the paper's weights. */
    PvfcSettings settings;
    require(pvfc_settings_default(0.04, dt, &settings), "pvfc_settings_default");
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

    /* The target: a 10 cm square with one corner lifted 5 cm; lx = ly = 1000 px. */
    PvfcCamera camera = {
        .point_count = 4,
        .points = {{0.05, 0.05, 0.0}, {-0.05, 0.05, 0.0}, {-0.05, -0.05, 0.0},
                   {0.05, -0.05, 0.05}},
        .lx = 1000.0,
        .ly = 1000.0,
        .fov = {.x_min = -240.0, .x_max = 240.0, .y_min = -320.0, .y_max = 320.0},
    };
    /* Where the camera starts (and the observer's estimate of it, exact here), and the
     * goal: the target 1.35 m ahead, turned a quarter turn about the optical axis. */
    PvfcPose g_co = {.rotation = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, .position = {0.2, 0.2, -1.35}};
    const PvfcPose goal = {.rotation = {{0, -1, 0}, {1, 0, 0}, {0, 0, 1}},
                           .position = {-0.22, -0.31, -1.35}};
    /* A tour's second goal: 25 cm closer, back across the image, an eighth of a turn. */
    const double c = 0.70710678118654752, sn = 0.70710678118654752;
    const PvfcPose second = {.rotation = {{c, -sn, 0}, {sn, c, 0}, {0, 0, 1}},
                             .position = {0.12, -0.08, -1.1}};
    PvfcPlannerSettings planner;
    require(pvfc_planner_settings_default(&planner), "pvfc_planner_settings_default");

    PvfcLoop *lp = NULL;
    require(pvfc_loop_new(&camera, &g_co, &goal, planned ? &planner : NULL, ctrl, &lp),
            "pvfc_loop_new"); /* the loop owns ctrl from here */

    double f[2 * 4];
    double min_margin = INFINITY;
    PvfcLoopOutput out;
    for (int k = 0; k < steps; k++) {
        /* Between a commit and the next command, the goal may move. */
        if (tour && switched < 0) {
            PvfcPoseDistance d;
            require(pvfc_loop_goal_distance(lp, &d), "pvfc_loop_goal_distance");
            if (d.position <= reached.position && d.rotation <= reached.rotation) {
                require(pvfc_loop_set_goal(lp, &second), "pvfc_loop_set_goal");
                switched = k;
                printf("switch %d\n", k);
            }
        }
        require(pvfc_camera_project(&camera, &g_co, f, 8), "pvfc_camera_project");
        const double m = margin(&camera.fov, f, 4);
        min_margin = m < min_margin ? m : min_margin;
        require(pvfc_loop_command(lp, k * dt, f, 8, &out), "pvfc_loop_command");
        if (k == 0) {
            printf("v0");
            for (int i = 0; i < 6; i++)
                printf(" %.17g", out.v_wc[i]);
            printf("\n");
        }
        /* The robot executes the velocity exactly, and says so. */
        move_camera(&g_co, out.v_wc, dt);
        require(pvfc_loop_commit(lp, out.v_wc), "pvfc_loop_commit");
    }

    /* The error to the (last) goal: goal^-1 g_co = (R_g^T R, R_g^T (p - p_g)). */
    const PvfcPose *last = tour ? &second : &goal;
    double e[3][3], dp[3], ep[3];
    for (int i = 0; i < 3; i++) {
        dp[i] = g_co.position[i] - last->position[i];
        for (int j = 0; j < 3; j++)
            e[i][j] = last->rotation[0][i] * g_co.rotation[0][j] +
                      last->rotation[1][i] * g_co.rotation[1][j] +
                      last->rotation[2][i] * g_co.rotation[2][j];
    }
    for (int i = 0; i < 3; i++)
        ep[i] = last->rotation[0][i] * dp[0] + last->rotation[1][i] * dp[1] +
                last->rotation[2][i] * dp[2];
    const double s = 0.5 * sqrt((e[2][1] - e[1][2]) * (e[2][1] - e[1][2]) +
                                (e[0][2] - e[2][0]) * (e[0][2] - e[2][0]) +
                                (e[1][0] - e[0][1]) * (e[1][0] - e[0][1]));
    const double theta = atan2(s, 0.5 * (e[0][0] + e[1][1] + e[2][2] - 1.0));
    printf("final %.17g %.17g %.17g %d\n", sqrt(ep[0] * ep[0] + ep[1] * ep[1] + ep[2] * ep[2]),
           theta, min_margin, (int)out.plan);
    pvfc_loop_free(lp); /* and its controller */
    return 0;
}
