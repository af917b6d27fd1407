#pragma once
// `fiberstick efficiency` and `fiberstick trajectory`.
#include <string>
#include <vector>

namespace fiberstick::app {

struct EfficiencyOptions {
    bool json = false;
    std::string method = "both";  // bisection | monte_carlo | both
    int threads = 0;              // 0: all cores
    double tolerance = 1e-8;      // limiting-trajectory psi tolerance, in U0 a_f
};
int efficiency(const std::string& scene_file, const std::vector<std::string>& overrides, const EfficiencyOptions& o);

int trajectory(const std::string& scene_file, const std::vector<std::string>& overrides, double y0,
               const std::string& csv);

}  // namespace fiberstick::app
