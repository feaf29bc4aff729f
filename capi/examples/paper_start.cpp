// paper_start.c in C++: the same run through the same header, with the controller owned by
// a std::unique_ptr and failures turned into exceptions. It prints exactly what the C
// program prints; capi/tests/c_example.rs compiles it with g++ and checks that.
//
// Build by hand (from the repository root, after `cargo build --release -p pvfc-capi`):
//   g++ -std=c++17 -O2 -ffp-contract=off -Icapi/include capi/examples/paper_start.cpp
//       target/release/libpvfc_capi.a -lm -lpthread -ldl -o paper_start_cpp
// (one command).
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>

#include "pvfc.h"

namespace {

// A failed call as an exception carrying the status name and the message.
void require(PvfcStatus status, const char *call) {
    if (status != PVFC_STATUS_OK) {
        throw std::runtime_error(std::string(call) + ": " + pvfc_status_name(status) + ": " +
                                 pvfc_last_error_message());
    }
}

struct Free {
    void operator()(PvfcController *ctrl) const { pvfc_controller_free(ctrl); }
};
using Controller = std::unique_ptr<PvfcController, Free>;

Controller make_controller(const PvfcSettings &settings, const PvfcWeights &weights) {
    PvfcController *raw = nullptr;
    require(pvfc_controller_new(&settings, &weights, &raw), "pvfc_controller_new");
    return Controller(raw);
}

int run(int steps) {
    const double dt = 0.002;
    PvfcSettings settings;
    require(pvfc_settings_default(0.04, dt, &settings), "pvfc_settings_default");

    PvfcWeights weights{};
    weights.q_pc = 0.003;
    weights.q_rc = 0.001;
    weights.q_pe = 0.0003;
    weights.q_re = 0.0001;
    const std::array<double, 12> r{0.105, 0.105, 15.0,  15.0, 15.0, 0.105,
                                   300.0, 300.0, 30.0,  30.0, 30.0, 300.0};
    for (std::size_t i = 0; i < r.size(); i++) {
        weights.r[i] = r[i];
    }
    weights.rho = 1.0;

    Controller ctrl = make_controller(settings, weights);

    const double c = std::sqrt(0.5);
    std::array<double, PVFC_NX> x{0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0};
    std::array<double, PVFC_NU> u{};
    std::array<double, PVFC_NX> dx{};

    for (int k = 0; k < steps; k++) {
        const double t = static_cast<double>(k) * dt;
        PvfcSolverStatus status;
        require(pvfc_controller_update(ctrl.get(), t, x.data(), u.data(), &status),
                "pvfc_controller_update");
        std::printf("u %d %.17g %.17g", k, t, status.optimality);
        for (double ui : u) {
            std::printf(" %.17g", ui);
        }
        std::printf("\n");
        require(pvfc_model_f(&weights, x.data(), u.data(), dx.data()), "pvfc_model_f");
        for (std::size_t i = 0; i < x.size(); i++) {
            x[i] += dt * dx[i];
        }
    }
    std::printf("x");
    for (double xi : x) {
        std::printf(" %.17g", xi);
    }
    std::printf("\n");

    PvfcStartReport report;
    require(pvfc_controller_start_report(ctrl.get(), &report), "pvfc_controller_start_report");
    std::printf("start cost %.17g residual %.17g minimum %d\n", report.cost, report.residual,
                static_cast<int>(report.is_minimum));

    std::array<double, PVFC_NX> bad = x;
    bad[3] = bad[4] = bad[5] = bad[6] = 0.0;
    const PvfcStatus refused =
        pvfc_controller_update(ctrl.get(), steps * dt, bad.data(), u.data(), nullptr);
    std::printf("error %s %s\n", pvfc_status_name(refused), pvfc_last_error_message());
    require(pvfc_controller_update(ctrl.get(), steps * dt, x.data(), u.data(), nullptr),
            "pvfc_controller_update");

    if (std::fabs(x[0]) >= 1e-3 || std::fabs(x[1]) >= 1e-3 || refused != PVFC_STATUS_INVALID_STATE) {
        std::fprintf(stderr, "the loop did not close, or the bad state was not refused\n");
        return 1;
    }
    return 0;
}

}  // namespace

int main(int argc, char **argv) {
    try {
        return run(argc > 1 ? std::atoi(argv[1]) : 1000);
    } catch (const std::exception &e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
}
