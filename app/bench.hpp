#pragma once
// `fiberstick bench impact`: the work-precision table of the normal-impact paths.
#include <string>

namespace fiberstick::app {

struct BenchOptions {
    bool json = false;
    std::string csv;          // also write the table here
    double min_seconds = 0.02;  // timing per (method, impact), repeated until this long
};

int bench_impact(const BenchOptions& options);

}  // namespace fiberstick::app

namespace fiberstick::app {
// `fiberstick bench flight`: time per trajectory and phi error against run time (Kuwabara).
int bench_flight(const BenchOptions& options);
}  // namespace fiberstick::app

namespace fiberstick::app {
// `fiberstick bench oblique`: time per oblique (3-D) impact against its error, and stuck particles to rest.
int bench_oblique(const BenchOptions& options);
// `fiberstick bench run`: particles per second of the default scene and the CPU split, at three contact tolerances.
int bench_run(const BenchOptions& options, int repeat);
}  // namespace fiberstick::app
