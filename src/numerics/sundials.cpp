#include "numerics/sundials.hpp"

#include "numerics/dense_ops.hpp"
#include "numerics/serial_vector_ops.hpp"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <limits>
#include <numeric>
#include <optional>
#include <string_view>

namespace fiberstick::sundials {

// ------------------------------------------------------------------------------------ handles
namespace detail {
void free_context(_SUNContext* p) noexcept { SUNContext_Free(&p); }
void free_vector(_generic_N_Vector* p) noexcept { N_VDestroy(p); }
void free_matrix(_generic_SUNMatrix* p) noexcept { SUNMatDestroy(p); }
void free_linear_solver(_generic_SUNLinearSolver* p) noexcept { SUNLinSolFree(p); }
void free_cvode(void* p) noexcept { CVodeFree(&p); }
}  // namespace detail

namespace {
template <class P>
P created(P p, const char* what) {
    if (!p) throw NumericalError(fmt::format("SUNDIALS: {} failed", what));
    return p;
}

sunindextype index(std::size_t n) { return static_cast<sunindextype>(n); }
}  // namespace

Context::Context() {
    SUNContext ctx = nullptr;
    if (SUNContext_Create(nullptr, &ctx) != 0) ctx = nullptr;
    Handle::operator=(Handle(created(ctx, "SUNContext_Create")));
}

Vector::Vector(std::size_t n, const Context& ctx)
    : Handle(created(N_VNew_Serial(index(n), ctx.get()), "N_VNew_Serial")),
      data_(N_VGetArrayPointer(get())),
      size_(n) {
    detail::install_serial_ops(get());  // clones made by CVODE copy the table
    N_VConst(0.0, get());
}

DenseMatrix::DenseMatrix(std::size_t rows, std::size_t cols, const Context& ctx)
    : Handle(created(SUNDenseMatrix(index(rows), index(cols), ctx.get()), "SUNDenseMatrix")) {
    detail::install_dense_matrix_ops(get());
}

DenseLinearSolver::DenseLinearSolver(const Vector& y, const DenseMatrix& A, const Context& ctx)
    : Handle(created(SUNLinSol_Dense(y.get(), A.get(), ctx.get()), "SUNLinSol_Dense")) {
    detail::install_dense_solver_ops(get());
}

CvodeMemory::CvodeMemory(Method method, const Context& ctx)
    : Handle(created(CVodeCreate(method == Method::bdf ? CV_BDF : CV_ADAMS, ctx.get()), "CVodeCreate")) {}

// -------------------------------------------------------------------------------- CvodeError
CvodeError::CvodeError(const std::string& message, std::string function, int flag, std::string flag_name,
                       double t, std::vector<double> state)
    : NumericalError(message),
      data_(std::make_shared<const Data>(
          Data{std::move(function), flag, std::move(flag_name), t, std::move(state)})) {}

// ------------------------------------------------------------------------------------- Cvode
struct Cvode::Impl {
    // Declaration order = reverse destruction order: CVODE memory first, context last.
    Context ctx;
    OdeSystem* sys;
    std::size_t n;
    Method method;
    Vector y;
    Vector dky_out;  // CVodeGetDky's target (dky())
    DenseMatrix A;
    DenseLinearSolver ls;
    CvodeMemory mem;
    SUNNonlinearSolver fixed_point = nullptr;  // owned; freed in ~Impl after mem

    double t = 0.0;
    bool ran = false;                  // CVode called since the last reinit
    std::vector<int> root_info;        // CVodeGetRootInfo buffer, size = root count
    std::exception_ptr pending;        // fatal exception from a callback, rethrown after CVode
    std::exception_ptr recoverable;    // last RecoverableError in this call (diagnosis only)
    std::optional<double> t_stop;      // re-armed at every reinit
    bool cvode_tstop_armed = false;    // CVODE may hold a stop time
    bool tstop_disarm_pending = false; // replace CVODE's stop time by +-inf at the next call
    char message[512] = {};            // last message from CVODE's error handler

    ~Impl() {
        mem.reset();
        if (fixed_point) SUNNonlinSolFree(fixed_point);
    }

    Impl(OdeSystem& system, Method m, Iteration iteration)
        : sys(&system),
          n(system.size()),
          method(m),
          y((n > 0 ? n : throw std::invalid_argument("sundials::Cvode: system of size 0")), ctx),
          dky_out(n, ctx),
          A(n, n, ctx),
          ls(y, A, ctx),
          mem(m, ctx) {
        check(CVodeSetErrHandlerFn(mem.get(), &Impl::error_handler, this), "CVodeSetErrHandlerFn");
        check(CVodeInit(mem.get(), &Impl::rhs_cb, 0.0, y.get()), "CVodeInit");
        check(CVodeSetUserData(mem.get(), this), "CVodeSetUserData");
        if (iteration == Iteration::fixed_point) {
            fixed_point = SUNNonlinSol_FixedPoint(y.get(), 0, ctx.get());
            if (!fixed_point) fail("SUNNonlinSol_FixedPoint", -1, 0.0);
            check(CVodeSetNonlinearSolver(mem.get(), fixed_point), "CVodeSetNonlinearSolver");
        } else {
            check(CVodeSetLinearSolver(mem.get(), ls.get(), A.get()), "CVodeSetLinearSolver");
        }
        check(CVodeSStolerances(mem.get(), 1e-6, 1e-12), "CVodeSStolerances");
        bind(system);
    }

    void bind(OdeSystem& system) {
        if (system.size() != n)
            throw std::invalid_argument(
                fmt::format("sundials::Cvode: system size {} differs from integrator size {}", system.size(), n));
        sys = &system;
        if (!fixed_point)  // fixed-point iteration has no linear solver and needs no Jacobian
            check(CVodeSetJacFn(mem.get(), system.has_jacobian() ? &Impl::jac_cb : nullptr), "CVodeSetJacFn");
        const std::size_t nroots = system.root_count();
        if (nroots != root_info.size() || nroots == 0) {
            check(CVodeRootInit(mem.get(), static_cast<int>(nroots), nroots ? &Impl::roots_cb : nullptr),
                  "CVodeRootInit");
            root_info.assign(nroots, 0);
        }
    }

    void check(int flag, const char* function) {
        if (flag < 0) [[unlikely]]
            fail(function, flag, t);
    }

    // ----- callbacks: never let an exception escape into CVODE
    template <class F>
    int guarded(bool allow_recoverable, F&& f) noexcept {
        if (pending) return -1;
        try {
            f();
            return 0;
        } catch (const RecoverableError&) {
            if (allow_recoverable) {
                recoverable = std::current_exception();
                return 1;
            }
            pending = std::current_exception();
        } catch (...) {
            pending = std::current_exception();
        }
        return -1;
    }

    static int rhs_cb(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
        auto* s = static_cast<Impl*>(user);
        return s->guarded(true, [&] { s->sys->rhs(t, NV_DATA_S(y), NV_DATA_S(ydot)); });
    }

    static int jac_cb(sunrealtype t, N_Vector y, N_Vector ydot, SUNMatrix J, void* user, N_Vector, N_Vector,
                      N_Vector) {
        auto* s = static_cast<Impl*>(user);
        return s->guarded(true, [&] { s->sys->jacobian(t, NV_DATA_S(y), NV_DATA_S(ydot), SM_DATA_D(J)); });
    }

    static int roots_cb(sunrealtype t, N_Vector y, sunrealtype* g, void* user) {
        auto* s = static_cast<Impl*>(user);
        return s->guarded(false, [&] { s->sys->roots(t, NV_DATA_S(y), g); });
    }

    static int weights_cb(N_Vector y, N_Vector w, void* user) {
        auto* s = static_cast<Impl*>(user);
        return s->guarded(false, [&] { s->sys->error_weights(NV_DATA_S(y), NV_DATA_S(w)); });
    }

    static void error_handler(int code, const char* module, const char* function, char* msg, void* user) {
        auto* s = static_cast<Impl*>(user);
        std::snprintf(s->message, sizeof s->message, "%s[%s %s] %s", code == CV_WARNING ? "warning " : "",
                      module ? module : "?", function ? function : "?", msg ? msg : "");
    }

    // ----- integration
    Result run(double t_out, int task, const char* what) {
        message[0] = '\0';
        recoverable = nullptr;
        if (tstop_disarm_pending) [[unlikely]] {
            // SUNDIALS 6.4 has no CVodeClearStopTime and keeps an unreached stop time across ReInit.
            constexpr double inf = std::numeric_limits<double>::infinity();
            check(CVodeSetStopTime(mem.get(), t_out >= t ? inf : -inf), "CVodeSetStopTime");
            tstop_disarm_pending = false;
        }
        double t_ret = t;
        const int flag = CVode(mem.get(), t_out, y.get(), &t_ret, task);
        t = t_ret;
        ran = true;
        if (pending) [[unlikely]]
            std::rethrow_exception(std::exchange(pending, nullptr));
        if (flag < 0) [[unlikely]]
            fail(what, flag, t_ret);
        switch (flag) {
            case CV_ROOT_RETURN:
                check(CVodeGetRootInfo(mem.get(), root_info.data()), "CVodeGetRootInfo");
                return {Status::root_found, t, root_info};
            case CV_TSTOP_RETURN:
                cvode_tstop_armed = false;  // CVODE disarms a stop time once reached
                return {Status::stop_time_reached, t, {}};
            default:
                return {Status::reached, t, {}};
        }
    }

    void reinit(double t0, std::span<const double> y0) {
        if (y0.size() != n)
            throw std::invalid_argument(
                fmt::format("sundials::Cvode::reinit: y0 has {} entries, expected {}", y0.size(), n));
        if (y0.data() != y.data()) std::copy(y0.begin(), y0.end(), y.data());
        message[0] = '\0';
        pending = nullptr;
        recoverable = nullptr;
        t = t0;
        check(CVodeReInit(mem.get(), t0, y.get()), "CVodeReInit");
        ran = false;
        if (t_stop) {
            check(CVodeSetStopTime(mem.get(), *t_stop), "CVodeSetStopTime");
            cvode_tstop_armed = true;
            tstop_disarm_pending = false;
        } else if (cvode_tstop_armed) {
            tstop_disarm_pending = true;
        }
    }

    // ----- failure report (cold path)
    [[noreturn]] [[gnu::cold]] void fail(const char* function, int flag, double t_reached) {
        char* name_c = CVodeGetReturnFlagName(flag);  // malloc'ed by CVODE
        std::string name = name_c ? name_c : "?";
        std::free(name_c);
        std::vector<double> state(y.data(), y.data() + n);

        std::string msg = fmt::format("CVODE failure in {}: {} (flag {}) at t = {}", function, name, flag, t_reached);
        if (message[0] != '\0') msg += fmt::format("\n  CVODE: {}", message);
        if (recoverable) {
            try {
                std::rethrow_exception(recoverable);
            } catch (const std::exception& e) {
                msg += fmt::format("\n  last recoverable callback failure: {}", e.what());
            } catch (...) {
            }
        }
        msg += fmt::format("\n  state y = [{}]", fmt::join(state, ", "));

        long nni = 0;
        const bool stepped = std::string_view(function) == "CVode" &&
                             CVodeGetNumNonlinSolvIters(mem.get(), &nni) == CV_SUCCESS && nni > 0;
        if (stepped) {
            Vector ele(n, ctx), ewt(n, ctx);
            if (CVodeGetEstLocalErrors(mem.get(), ele.get()) == CV_SUCCESS &&
                CVodeGetErrWeights(mem.get(), ewt.get()) == CV_SUCCESS) {
                std::vector<std::size_t> idx(n);
                std::iota(idx.begin(), idx.end(), std::size_t{0});
                auto weighted = [&](std::size_t i) { return std::abs(ele.data()[i]) * ewt.data()[i]; };
                auto key = [&](std::size_t i) {  // NaN first (and a strict weak order for sorting)
                    const double w = weighted(i);
                    return std::isnan(w) ? std::numeric_limits<double>::infinity() : w;
                };
                const std::size_t shown = std::min<std::size_t>(n, 5);
                std::partial_sort(idx.begin(), idx.begin() + static_cast<std::ptrdiff_t>(shown), idx.end(),
                                  [&](std::size_t a, std::size_t b) { return key(a) > key(b); });
                msg += "\n  largest weighted local errors |ele*ewt| of the last step attempt:";
                for (std::size_t k = 0; k < shown; ++k) {
                    const std::size_t i = idx[k];
                    msg += fmt::format("\n    y[{}]: {:.3g} (ele {:.3g}, y {})", i, weighted(i), ele.data()[i], state[i]);
                }
            }
        }
        throw CvodeError(msg, function, flag, std::move(name), t_reached, std::move(state));
    }
};

Cvode::Cvode(OdeSystem& system, Method method, Iteration iteration)
    : impl_(std::make_unique<Impl>(system, method, iteration)) {}
Cvode::~Cvode() = default;
Cvode::Cvode(Cvode&&) noexcept = default;
Cvode& Cvode::operator=(Cvode&&) noexcept = default;

void Cvode::reinit(double t0, std::span<const double> y0) { impl_->reinit(t0, y0); }

void Cvode::reinit(OdeSystem& system, double t0, std::span<const double> y0) {
    impl_->bind(system);
    impl_->reinit(t0, y0);
}

Result Cvode::advance(double t_out) { return impl_->run(t_out, CV_NORMAL, "CVode"); }
Result Cvode::step(double t_out) { return impl_->run(t_out, CV_ONE_STEP, "CVode"); }

double Cvode::t() const noexcept { return impl_->t; }
std::span<const double> Cvode::state() const noexcept { return impl_->y.span(); }
std::size_t Cvode::size() const noexcept { return impl_->n; }

void Cvode::dky(double t, int k, std::span<double> out) const {
    Impl& s = *impl_;
    if (out.size() != s.n) throw std::invalid_argument("sundials::Cvode::dky: output of the wrong size");
    s.check(CVodeGetDky(s.mem.get(), t, k, s.dky_out.get()), "CVodeGetDky");
    std::copy(s.dky_out.data(), s.dky_out.data() + s.n, out.begin());
}

double Cvode::next_step() const {
    double h = 0.0;
    impl_->check(CVodeGetCurrentStep(impl_->mem.get(), &h), "CVodeGetCurrentStep");
    return h;
}
std::size_t Cvode::root_count() const noexcept { return impl_->root_info.size(); }
Method Cvode::method() const noexcept { return impl_->method; }
OdeSystem& Cvode::system() const noexcept { return *impl_->sys; }

Stats Cvode::stats() const {
    Impl& s = *impl_;
    void* mem = s.mem.get();
    Stats st;
    int qlast = 0, qcur = 0;
    double h_used = 0, h_cur = 0, t_cur = 0;
    s.check(CVodeGetIntegratorStats(mem, &st.steps, &st.rhs_evals, &st.linear_setups, &st.error_test_fails, &qlast,
                                    &qcur, &h_used, &st.last_step, &h_cur, &t_cur),
            "CVodeGetIntegratorStats");
    s.check(CVodeGetNonlinSolvStats(mem, &st.nonlinear_iters, &st.nonlinear_conv_fails), "CVodeGetNonlinSolvStats");
    s.check(CVodeGetNumGEvals(mem, &st.root_evals), "CVodeGetNumGEvals");
    // The linear solver's counters are reset at the first CVode call after CVodeReInit only.
    if (s.ran && !s.fixed_point) s.check(CVodeGetNumJacEvals(mem, &st.jacobian_evals), "CVodeGetNumJacEvals");
    return st;
}

void Cvode::set_tolerances(double rtol, double atol) {
    impl_->check(CVodeSStolerances(impl_->mem.get(), rtol, atol), "CVodeSStolerances");
}

void Cvode::use_system_error_weights() {
    impl_->check(CVodeWFtolerances(impl_->mem.get(), &Impl::weights_cb), "CVodeWFtolerances");
}

void Cvode::set_tolerances(double rtol, std::span<const double> atol) {
    Impl& s = *impl_;
    if (atol.size() != s.n)
        throw std::invalid_argument(
            fmt::format("sundials::Cvode::set_tolerances: atol has {} entries, expected {}", atol.size(), s.n));
    Vector v(s.n, s.ctx);  // CVODE copies it
    std::copy(atol.begin(), atol.end(), v.data());
    s.check(CVodeSVtolerances(s.mem.get(), rtol, v.get()), "CVodeSVtolerances");
}

void Cvode::set_max_steps(long max_steps) {
    impl_->check(CVodeSetMaxNumSteps(impl_->mem.get(), max_steps), "CVodeSetMaxNumSteps");
}

void Cvode::set_max_step(double h_max) { impl_->check(CVodeSetMaxStep(impl_->mem.get(), h_max), "CVodeSetMaxStep"); }

void Cvode::set_fixed_step_bounds(double eta_min, double eta_max) {
    impl_->check(CVodeSetEtaFixedStepBounds(impl_->mem.get(), eta_min, eta_max), "CVodeSetEtaFixedStepBounds");
}
void Cvode::set_init_step(double h0) { impl_->check(CVodeSetInitStep(impl_->mem.get(), h0), "CVodeSetInitStep"); }

void Cvode::set_stop_time(double t_stop) {
    Impl& s = *impl_;
    s.check(CVodeSetStopTime(s.mem.get(), t_stop), "CVodeSetStopTime");
    s.t_stop = t_stop;
    s.cvode_tstop_armed = true;
    s.tstop_disarm_pending = false;
}

void Cvode::clear_stop_time() {
    Impl& s = *impl_;
    s.t_stop.reset();
    if (s.cvode_tstop_armed) s.tstop_disarm_pending = true;
}

void Cvode::set_root_directions(std::span<const int> directions) {
    Impl& s = *impl_;
    if (directions.size() != s.root_info.size())
        throw std::invalid_argument(fmt::format("sundials::Cvode::set_root_directions: {} entries, expected {}",
                                                directions.size(), s.root_info.size()));
    if (directions.empty()) return;
    // CVODE copies the array; it takes a non-const pointer only.
    s.check(CVodeSetRootDirection(s.mem.get(), const_cast<int*>(directions.data())), "CVodeSetRootDirection");
}

void Cvode::set_no_inactive_root_warn() {
    impl_->check(CVodeSetNoInactiveRootWarn(impl_->mem.get()), "CVodeSetNoInactiveRootWarn");
}

}  // namespace fiberstick::sundials
