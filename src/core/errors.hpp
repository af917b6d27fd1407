#pragma once
// Error types of fiberstick. Each maps to one process exit code (see app/):
//   InputError     -> 2  (bad scene file, bad override, bad command-line value)
//   NumericalError -> 3  (a solver failed; the message carries its diagnosis and state)
#include <stdexcept>
#include <string>

namespace fiberstick {

class InputError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

class NumericalError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

}  // namespace fiberstick
