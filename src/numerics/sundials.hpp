#pragma once
// Thin RAII layer around SUNDIALS 6.4 CVODE (serial N_Vector, dense matrix, dense linear solver).
//
// * Handles (Context, Vector, DenseMatrix, DenseLinearSolver, CvodeMemory) are move-only owners.
// * Cvode integrates an OdeSystem, which knows nothing of SUNDIALS. Create one per thread and reuse
//   it through reinit(): creation allocates, reinit/advance/step do not allocate.
// * Callbacks never let a C++ exception unwind through CVODE: it is caught, CVODE is told to stop
//   (return -1) and the original exception is rethrown from advance()/step(). Throw
//   RecoverableError from rhs() or jacobian() to make CVODE retry with a smaller step (return +1).
// * Any negative CVODE return flag becomes a CvodeError (a NumericalError) whose message carries
//   the function, flag name, time, state and the largest weighted local error estimates.
// SUNDIALS headers are not needed by users of this header.
#include <cstddef>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "core/errors.hpp"

// Opaque SUNDIALS types (the pointees of SUNContext, N_Vector, SUNMatrix, SUNLinearSolver).
struct _SUNContext;
struct _generic_N_Vector;
struct _generic_SUNMatrix;
struct _generic_SUNLinearSolver;

namespace fiberstick::sundials {

enum class Method { bdf, adams };
// Nonlinear iteration: Newton with the dense solver (stiff problems), or fixed point (cheaper
// per step for non-stiff Adams integration; no Jacobian).
enum class Iteration { newton, fixed_point };

namespace detail {
void free_context(_SUNContext* p) noexcept;
void free_vector(_generic_N_Vector* p) noexcept;
void free_matrix(_generic_SUNMatrix* p) noexcept;
void free_linear_solver(_generic_SUNLinearSolver* p) noexcept;
void free_cvode(void* p) noexcept;

// Move-only owner of one SUNDIALS object.
template <class P, void (*Free)(P) noexcept>
class Handle {
public:
    Handle() = default;
    explicit Handle(P p) noexcept : p_(p) {}
    ~Handle() { reset(); }
    Handle(Handle&& o) noexcept : p_(std::exchange(o.p_, nullptr)) {}
    Handle& operator=(Handle&& o) noexcept {
        if (this != &o) {
            reset();
            p_ = std::exchange(o.p_, nullptr);
        }
        return *this;
    }
    P get() const noexcept { return p_; }
    explicit operator bool() const noexcept { return p_ != nullptr; }
    void reset() noexcept {
        if (p_) Free(std::exchange(p_, nullptr));
    }

private:
    P p_ = nullptr;
};
}  // namespace detail

// SUNContext. Never shared between threads; must outlive every object created with it.
class Context : public detail::Handle<_SUNContext*, &detail::free_context> {
public:
    Context();  // SUNContext_Create(nullptr, ...)
};

// Serial N_Vector of length n, zero-initialised.
class Vector : public detail::Handle<_generic_N_Vector*, &detail::free_vector> {
public:
    Vector() = default;
    Vector(std::size_t n, const Context& ctx);
    Vector(Vector&& o) noexcept
        : Handle(std::move(o)), data_(std::exchange(o.data_, nullptr)), size_(std::exchange(o.size_, 0)) {}
    Vector& operator=(Vector&& o) noexcept {
        if (this == &o) return *this;
        Handle::operator=(std::move(o));
        data_ = std::exchange(o.data_, nullptr);
        size_ = std::exchange(o.size_, 0);
        return *this;
    }
    double* data() noexcept { return data_; }
    const double* data() const noexcept { return data_; }
    std::size_t size() const noexcept { return size_; }
    std::span<double> span() noexcept { return {data_, size_}; }
    std::span<const double> span() const noexcept { return {data_, size_}; }

private:
    double* data_ = nullptr;
    std::size_t size_ = 0;
};

// Dense rows x cols SUNMatrix (column-major storage).
class DenseMatrix : public detail::Handle<_generic_SUNMatrix*, &detail::free_matrix> {
public:
    DenseMatrix() = default;
    DenseMatrix(std::size_t rows, std::size_t cols, const Context& ctx);
};

// SUNLinSol_Dense for the square matrix A and vectors shaped like y.
class DenseLinearSolver : public detail::Handle<_generic_SUNLinearSolver*, &detail::free_linear_solver> {
public:
    DenseLinearSolver() = default;
    DenseLinearSolver(const Vector& y, const DenseMatrix& A, const Context& ctx);
};

// CVODE memory block (CVodeCreate / CVodeFree).
class CvodeMemory : public detail::Handle<void*, &detail::free_cvode> {
public:
    CvodeMemory() = default;
    CvodeMemory(Method method, const Context& ctx);
};

// ---------------------------------------------------------------------------------------------
// The physics side. All arrays have size() entries (J: size() x size(), column-major,
// J[i + j*n] = d ydot_i / d y_j, zeroed by CVODE before each call).
// rhs() and jacobian() may throw RecoverableError to ask CVODE for a smaller step; any other
// exception (and any exception from roots()) stops the integration and is rethrown to the caller.
struct OdeSystem {
    virtual ~OdeSystem() = default;
    virtual std::size_t size() const = 0;
    virtual void rhs(double t, const double* y, double* ydot) = 0;
    virtual bool has_jacobian() const { return false; }
    virtual void jacobian(double /*t*/, const double* /*y*/, const double* /*ydot*/, double* /*J*/) {}
    virtual std::size_t root_count() const { return 0; }
    virtual void roots(double /*t*/, const double* /*y*/, double* /*g*/) {}
    // Error weights w_i = 1/(rtol |y_i| + atol_i) of the system's own making (Cvode::use_system_error_weights).
    virtual void error_weights(const double* /*y*/, double* /*w*/) {}
};

// Thrown by a callback: "cannot evaluate here, try a smaller step" (CVODE return value +1).
// If CVODE gives up, the resulting CvodeError quotes the last such message.
class RecoverableError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// A failed CVODE call. what() is the full diagnosis; the data is also available separately.
class CvodeError : public NumericalError {
public:
    CvodeError(const std::string& message, std::string function, int flag, std::string flag_name, double t,
               std::vector<double> state);
    const std::string& function() const noexcept { return data_->function; }    // e.g. "CVode"
    int flag() const noexcept { return data_->flag; }                           // e.g. -1
    const std::string& flag_name() const noexcept { return data_->flag_name; }  // e.g. "CV_TOO_MUCH_WORK"
    double t() const noexcept { return data_->t; }                              // time reached
    const std::vector<double>& state() const noexcept { return data_->state; }  // state at t()

private:
    struct Data {
        std::string function;
        int flag;
        std::string flag_name;
        double t;
        std::vector<double> state;
    };
    std::shared_ptr<const Data> data_;  // shared: copying the exception cannot throw
};

enum class Status {
    reached,            // advance: t == t_out; step: one internal step taken, t is the new time
    root_found,         // a root function crossed zero at t (see Result::roots)
    stop_time_reached,  // t == the stop time (set_stop_time)
};

struct Result {
    Status status;
    double t;
    // Only when status == root_found: one entry per root function, +1 (g_i crossed upwards),
    // -1 (downwards), 0 (no root). Points into the integrator; valid until its next call.
    std::span<const int> roots;
    bool root_found() const noexcept { return status == Status::root_found; }
};

// Counters since the last reinit() (CVODE resets them there).
struct Stats {
    long steps = 0;
    long rhs_evals = 0;  // excludes evaluations for difference-quotient Jacobians
    long root_evals = 0;
    long error_test_fails = 0;
    long nonlinear_iters = 0;
    long nonlinear_conv_fails = 0;
    long jacobian_evals = 0;  // analytic or difference-quotient
    long linear_setups = 0;
    double last_step = 0.0;
};

// CVODE (BDF or Adams, Newton iteration with a dense direct solver; the analytic Jacobian is used
// when system.has_jacobian()). The system is not owned and must outlive its use.
// Settings persist across reinit(). Defaults: rtol 1e-6, atol 1e-12, max 500 steps per call,
// no max step, estimated initial step, no stop time, roots detected in both directions.
class Cvode {
public:
    explicit Cvode(OdeSystem& system, Method method = Method::bdf, Iteration iteration = Iteration::newton);
    ~Cvode();
    Cvode(Cvode&&) noexcept;
    Cvode& operator=(Cvode&&) noexcept;

    // Start a new run at (t0, y0): cheap, no allocation. y0 may alias state().
    void reinit(double t0, std::span<const double> y0);
    // Same, with another system of the same size (e.g. the next phase); re-registers its roots
    // (root directions reset to "both" if the number of roots changes) and its Jacobian.
    void reinit(OdeSystem& system, double t0, std::span<const double> y0);

    Result advance(double t_out);  // CV_NORMAL: integrate to t_out (or to a root / the stop time)
    Result step(double t_out);     // CV_ONE_STEP: one internal step towards t_out (may pass it)

    double t() const noexcept;
    std::span<const double> state() const noexcept;
    // The k-th derivative of the interpolating polynomial at t in the last step [t - h_last, t]
    // (CVodeGetDky), into out (size() entries). No allocation.
    void dky(double t, int k, std::span<double> out) const;
    // The step size CVODE will attempt next (CVodeGetCurrentStep).
    double next_step() const;
    std::size_t size() const noexcept;
    std::size_t root_count() const noexcept;
    Method method() const noexcept;
    OdeSystem& system() const noexcept;
    Stats stats() const;

    void set_tolerances(double rtol, double atol);
    void set_tolerances(double rtol, std::span<const double> atol);  // atol.size() == size()
    // Error weights from OdeSystem::error_weights instead of rtol/atol (CVodeWFtolerances).
    void use_system_error_weights();
    void set_max_steps(long max_steps);  // per advance() call; 0: CVODE default (500), < 0: unlimited
    void set_max_step(double h_max);     // 0: unlimited
    void set_init_step(double h0);       // 0: estimated by CVODE
    // Keep h and the order while the estimated step ratio lies in [eta_min, eta_max]
    // (CVodeSetEtaFixedStepBounds; CVODE's defaults 0 and 1.5).
    void set_fixed_step_bounds(double eta_min, double eta_max);

    // Stop exactly at t_stop (never step past it). Armed again by every reinit(); CVODE disarms it
    // once reached within a run.
    void set_stop_time(double t_stop);
    void clear_stop_time();
    // One entry per root: +1 only upward crossings, -1 only downward, 0 both.
    void set_root_directions(std::span<const int> directions);
    void set_no_inactive_root_warn();  // silence CVODE when a run starts exactly on a root surface

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace fiberstick::sundials
