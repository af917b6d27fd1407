#pragma once
// Compiled replacements for the serial N_Vector's operations (private to numerics).
//
// Debian's libsundials 6.4.1 is built without optimisation (its object code keeps every local on
// the stack), so for the 4- or 6-component state of a flight most of a CVODE step went
// into N_VLinearSum_Serial and friends. install_serial_ops() points a serial vector's operation
// table at these functions: the same arithmetic in the same order, case by case, so results are
// bit-identical to the library's, and the fused and vector-array operations CVODE calls (which
// otherwise fall back to loops of single operations) are provided as well. Clones copy the table.
struct _generic_N_Vector;

namespace fiberstick::sundials::detail {
void install_serial_ops(_generic_N_Vector* v) noexcept;
}
