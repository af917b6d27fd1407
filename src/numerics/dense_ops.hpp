#pragma once
// Compiled replacements for the dense SUNMatrix and SUNLinSol_Dense operations CVODE's BDF path
// calls at every Newton setup and solve (private to numerics), for the same reason as
// serial_vector_ops.hpp: Debian's libsundials 6.4.1 is built without optimisation. Same
// algorithms (partial-pivoting LU by columns, as SUNDlsMat_denseGETRF/GETRS) in the same order,
// so results are bit-identical to the library's. Clones of a matrix keep the operations.
struct _generic_SUNMatrix;
struct _generic_SUNLinearSolver;

namespace fiberstick::sundials::detail {
void install_dense_matrix_ops(_generic_SUNMatrix* A) noexcept;
void install_dense_solver_ops(_generic_SUNLinearSolver* S) noexcept;
}
