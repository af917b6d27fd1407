#pragma once
// Runs a shell command for the command-line tests: its exit code and its output (stdout; add
// 2>&1 to the command for stderr too).
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace fiberstick::test {

struct ShellRun {
    int code = -1;    // exit status, -1 when the command did not exit normally
    std::string out;
};

inline ShellRun run_shell(const std::string& cmd) {
    FILE* p = popen(cmd.c_str(), "r");
    ShellRun r;
    std::array<char, 4096> buf{};
    while (p && fgets(buf.data(), buf.size(), p)) r.out += buf.data();
    const int status = p ? pclose(p) : -1;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

}  // namespace fiberstick::test
