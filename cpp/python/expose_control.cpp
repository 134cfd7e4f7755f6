// Bindings of the control laws: dqa::Admittance, dqa::InnerLoop<N>, dqa::ClosedLoop<N> (N = 7:
// InnerLoop7/ClosedLoop7, N = Dynamic: InnerLoopX/ClosedLoopX), dqa::saturate, and the scalar
// helpers of the admittance step (for the tests against the NumPy reference).
// State vectors are exposed as NumPy views of the C++ objects' memory (they keep the object
// alive), so the Python objects read and write the state the C++ step advances.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/tuple.h>

#include <cstdint>
#include <limits>
#include <string>

#include "dqadmittance/closed_loop.hpp"
#include "expose.hpp"

namespace nb = nanobind;

namespace dqa::py {
namespace {

using In = nb::ndarray<const double, nb::device::cpu>;
using In1 = nb::ndarray<const double, nb::ndim<1>, nb::device::cpu>;
using In2 = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;
using Log2 = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Counts = nb::ndarray<std::int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using NpOut = nb::ndarray<nb::numpy, double>;

[[noreturn]] void bad_shape(const char* name, const std::string& want) {
  throw nb::value_error((std::string(name) + " must have shape " + want).c_str());
}

/// copy a 1-D float64 array (any stride) of `size` entries into dst
template <typename V>
inline void load1(V& dst, const In1& a, Eigen::Index size, const char* name) {
  if (static_cast<Eigen::Index>(a.shape(0)) != size) bad_shape(name, "(" + std::to_string(size) + ",)");
  const double* p = a.data();
  const int64_t s = a.stride(0);
  for (Eigen::Index i = 0; i < size; ++i) dst(i) = p[i * s];
}

/// copy a 2-D float64 array (any strides) of rows × cols into dst
template <typename M>
inline void load2(M& dst, const In2& a, Eigen::Index rows, Eigen::Index cols, const char* name) {
  if (static_cast<Eigen::Index>(a.shape(0)) != rows || static_cast<Eigen::Index>(a.shape(1)) != cols)
    bad_shape(name, "(" + std::to_string(rows) + ", " + std::to_string(cols) + ")");
  const double* p = a.data();
  const int64_t s0 = a.stride(0), s1 = a.stride(1);
  for (Eigen::Index j = 0; j < cols; ++j)
    for (Eigen::Index i = 0; i < rows; ++i) dst(i, j) = p[i * s0 + j * s1];
}

/// a new NumPy array (owning a copy of `n` doubles), shape given
NpOut new_array(const double* src, std::initializer_list<size_t> shape) {
  size_t n = 1;
  for (size_t s : shape) n *= s;
  double* buf = new double[n];
  for (size_t i = 0; i < n; ++i) buf[i] = src[i];
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return NpOut(buf, shape.size(), shape.begin(), owner);
}

/// a NumPy view of `n` doubles owned by the Python object `self`
NpOut view(double* data, size_t n, nb::handle self) {
  size_t shape[1] = {n};
  return NpOut(data, 1, shape, self);
}

template <int N>
void load_terms(Terms<N>& t, int n, const In1& x, const In2& J, const In2& J_dot, const In2& M, const In2& C,
                const In1& g) {
  load1(t.x, x, 8, "x");
  load2(t.J, J, 8, n, "J");
  load2(t.J_dot, J_dot, 8, n, "J_dot");
  load2(t.M, M, n, n, "M");
  load2(t.C, C, n, n, "C");
  load1(t.g, g, n, "g");
}

/// InnerLoop<N> with the buffers of its Python calls
template <int N>
struct PyInner {
  InnerLoop<N> loop;
  Terms<N> terms;
  VecN<N> dq, tau;
  Vec8 x_c, x_c_dot, x_c_ddot;
  Vec6 wrench_c;
  PyInner(const InnerParams<N>& p, const VecN<N>& a0)
      : loop(p, a0), terms(loop.n()), dq(loop.n()), tau(loop.n()) {}
};

/// ClosedLoop<N> with the buffers of its Python calls and the log it writes into
template <int N>
struct PyClosed {
  Admittance& adm;
  PyInner<N>& inner;
  ClosedLoop<N> loop;
  Terms<N> terms;
  VecN<N> q, dq, q_true, tau;
  Vec6 wrench;
  Vec8 x_d, x_d_dot, x_d_ddot;
  bool clipped = false;
  Counts counts;
  Log2 log;
  PyClosed(Admittance& a, PyInner<N>& i, const VecN<N>& tau_max, Counts c)
      : adm(a), inner(i), loop(a, i.loop, tau_max), terms(i.loop.n()), q(i.loop.n()), dq(i.loop.n()),
        q_true(i.loop.n()), tau(VecN<N>::Zero(i.loop.n())), x_d(Vec8::Zero()), x_d_dot(Vec8::Zero()),
        x_d_ddot(Vec8::Zero()), counts(c) {
    if (static_cast<int>(counts.shape(0)) != i.loop.n()) bad_shape("saturation counts", "(n,)");
    loop.set_saturation_counts(counts.data());
  }
};

template <int N>
void bind_inner(nb::module_& m, const char* inner_name, const char* closed_name) {
  using P = PyInner<N>;
  nb::class_<P>(m, inner_name, "dqa::InnerLoop<N>: TIDFL (kind 0), TPID (1) or TAC (2) with its state inside")
      .def(
          "__init__",
          [](P* self, int kind, double Ts, const In1& kp, const In1& kd, const In1& ki, const In1& limit, double rcond,
             double dls_epsilon, double dls_lambda_max, double k_null, const In1& a_hat0) {
            const int n = static_cast<int>(kp.shape(0));
            if (N != Eigen::Dynamic && n != N) bad_shape("kp", "(" + std::to_string(N) + ",)");
            if (kind < 0 || kind > 2) throw nb::value_error("kind must be 0 (TIDFL), 1 (TPID) or 2 (TAC)");
            InnerParams<N> p(n);
            p.kind = static_cast<InnerKind>(kind);
            p.Ts = Ts;
            load1(p.kp, kp, n, "kp");
            load1(p.kd, kd, n, "kd");
            load1(p.ki, ki, n, "ki");
            load1(p.integral_limit, limit, 8, "integral_limit");
            p.pinv = PinvOptions{rcond, dls_epsilon, dls_lambda_max};
            p.null_space_damping = k_null;
            VecN<N> a0(n);
            load1(a0, a_hat0, n, "a_hat0");
            new (self) P(p, a0);
          },
          nb::arg("kind"), nb::arg("Ts"), nb::arg("kp"), nb::arg("kd"), nb::arg("ki"), nb::arg("integral_limit"),
          nb::arg("rcond"), nb::arg("dls_epsilon"), nb::arg("dls_lambda_max"), nb::arg("null_space_damping"),
          nb::arg("a_hat0"))
      .def(
          "set_tac",
          [](P& s, double alpha, const In1& L, const In1& Lambda, bool fig3, bool conditioning, double rate_limit,
             bool clip_to_region) {
            auto& p = s.loop.params();
            p.alpha = alpha;
            load1(p.L, L, s.loop.n(), "L");
            load1(p.Lambda, Lambda, s.loop.n(), "Lambda");
            p.fig3 = fig3;
            p.conditioning = conditioning;
            p.rate_limit = rate_limit;
            p.clip_to_region = clip_to_region;
          },
          nb::arg("alpha"), nb::arg("L"), nb::arg("Lambda"), nb::arg("fig3"), nb::arg("conditioning") = true,
          nb::arg("rate_limit") = std::numeric_limits<double>::infinity(), nb::arg("clip_to_region") = false,
          "TAC's α, L, Λ (diagonals), the projection reading (True: fig3) and the departures from the paper "
          "(conditioning False: no D̄; rate_limit: |â̇_i| bound, inf = none; clip_to_region: â clipped into Ω)")
      .def_prop_rw(
          "fig3", [](P& s) { return s.loop.params().fig3; }, [](P& s, bool v) { s.loop.params().fig3 = v; })
      .def_prop_ro("n", [](P& s) { return s.loop.n(); })
      .def_prop_ro(
          "integral", [](nb::handle h) { P& s = nb::cast<P&>(h); return view(s.loop.integral().data(), 8, h); },
          "∫ vec8 x̃ dt, a view of the C++ state (8,)")
      .def_prop_ro(
          "a_hat",
          [](nb::handle h) {
            P& s = nb::cast<P&>(h);
            return view(s.loop.a_hat().data(), static_cast<size_t>(s.loop.n()), h);
          },
          "TAC's â, a view of the C++ state (n,)")
      .def(
          "step",
          [](P& s, const In1& dq, const In1& x, const In2& J, const In2& J_dot, const In2& M, const In2& C,
             const In1& g, const In1& x_c, const In1& x_c_dot, const In1& x_c_ddot, const In1& wrench_c) -> nb::object {
            const int n = s.loop.n();
            load1(s.dq, dq, n, "dq");
            load_terms<N>(s.terms, n, x, J, J_dot, M, C, g);
            load1(s.x_c, x_c, 8, "x_c");
            load1(s.x_c_dot, x_c_dot, 8, "x_c_dot");
            load1(s.x_c_ddot, x_c_ddot, 8, "x_c_ddot");
            load1(s.wrench_c, wrench_c, 6, "wrench_c");
            if (!s.loop.step(s.dq, s.terms, s.x_c, s.x_c_dot, s.x_c_ddot, s.wrench_c, s.tau)) return nb::none();
            const auto& d = s.loop.diagnostics();
            const size_t un = static_cast<size_t>(n);
            NpOut tau = new_array(s.tau.data(), {un});
            if (s.loop.params().kind != InnerKind::Tac) return nb::make_tuple(tau, d.cond_M);
            bool* flags = new bool[un];
            for (int i = 0; i < n; ++i) flags[i] = d.projected(i);
            nb::capsule owner(flags, [](void* p) noexcept { delete[] static_cast<bool*>(p); });
            size_t shape[1] = {un};
            nb::ndarray<nb::numpy, bool> projected(flags, 1, shape, owner);
            return nb::make_tuple(tau, d.cond_M, d.cond_MD, new_array(d.a_hat.data(), {un}), d.beta_min, d.beta_max,
                                  projected, d.bounds_valid, d.md_indefinite);
          },
          nb::arg("dq").noconvert(), nb::arg("x").noconvert(), nb::arg("J").noconvert(), nb::arg("J_dot").noconvert(),
          nb::arg("M").noconvert(), nb::arg("C").noconvert(), nb::arg("g").noconvert(), nb::arg("x_c").noconvert(),
          nb::arg("x_c_dot").noconvert(), nb::arg("x_c_ddot").noconvert(), nb::arg("wrench_c").noconvert(),
          "(dq, x, J, J_dot, M, C, g, x_c, x_c_dot, x_c_ddot, wrench_c) -> None if an input is not finite "
          "(nothing updated), else (tau, cond_M) or, for TAC, (tau, cond_M, cond_MD, a_hat before, beta_min, "
          "beta_max, projected, bounds_valid, md_indefinite)");

  using Q = PyClosed<N>;
  nb::class_<Q>(m, closed_name,
                "dqa::ClosedLoop<N>: admittance + inner loop + saturation + the log row, one call per step")
      .def(
          "__init__",
          [](Q* self, Admittance& a, P& inner, const In1& tau_max, Counts counts) {
            VecN<N> tm(inner.loop.n());
            load1(tm, tau_max, inner.loop.n(), "tau_max");
            new (self) Q(a, inner, tm, counts);
          },
          nb::arg("admittance"), nb::arg("inner"), nb::arg("tau_max"), nb::arg("saturation_counts").noconvert(),
          nb::keep_alive<1, 2>(), nb::keep_alive<1, 3>(),
          "the parts are held by reference (their state is this loop's); saturation_counts: int64 (n,), "
          "incremented per clipped joint")
      .def(
          "bind_log",
          [](Q& s, Log2 log) {
            if (static_cast<int>(log.shape(1)) != s.loop.width())
              bad_shape("log", "(T, " + std::to_string(s.loop.width()) + ")");
            s.log = log;
          },
          nb::arg("log").noconvert(), "the (T, width) C-contiguous float64 array whose row k step(k, ...) writes")
      .def_prop_ro("width", [](Q& s) { return s.loop.width(); })
      .def(
          "set_target",
          [](Q& s, const In1& x_d, const In1& x_d_dot, const In1& x_d_ddot) {
            load1(s.x_d, x_d, 8, "x_d");
            load1(s.x_d_dot, x_d_dot, 8, "x_d_dot");
            load1(s.x_d_ddot, x_d_ddot, 8, "x_d_ddot");
          },
          "vec8 of x_d, ẋ_d, ẍ_d for the next steps")
      .def_prop_ro(
          "tau", [](nb::handle h) { Q& s = nb::cast<Q&>(h); return view(s.tau.data(), static_cast<size_t>(s.tau.size()), h); },
          "τ of the last step (n,): applied (Ok), 0 or NaN (BadInput, BadWrench), the command (BadTorque); a view")
      .def_prop_ro("clipped", [](Q& s) { return s.clipped; }, "whether the last step's τ was saturated")
      .def(
          "step",
          [](Q& s, size_t k, const In1& q, const In1& dq, const In1& q_true, const In1& wrench, const In1& x,
             const In2& J, const In2& J_dot, const In2& M, const In2& C, const In1& g) {
            if (!s.log.is_valid() || k >= s.log.shape(0)) throw nb::index_error("step k outside the bound log");
            const int n = s.inner.loop.n();
            load1(s.q, q, n, "q");
            load1(s.dq, dq, n, "dq");
            load1(s.q_true, q_true, n, "q_true");
            load1(s.wrench, wrench, 6, "wrench");
            load_terms<N>(s.terms, n, x, J, J_dot, M, C, g);
            double* row = s.log.data() + k * s.log.shape(1);
            return static_cast<int>(s.loop.step(s.q, s.dq, s.q_true, s.wrench, s.x_d, s.x_d_dot, s.x_d_ddot, s.terms,
                                                s.tau, s.clipped, row));
          },
          nb::arg("k"), nb::arg("q").noconvert(), nb::arg("dq").noconvert(), nb::arg("q_true").noconvert(),
          nb::arg("wrench").noconvert(), nb::arg("x").noconvert(), nb::arg("J").noconvert(),
          nb::arg("J_dot").noconvert(), nb::arg("M").noconvert(), nb::arg("C").noconvert(), nb::arg("g").noconvert(),
          "one control step writing log row k; returns the status (0 Ok, 1 BadWrench, 2 BadInput, 3 BadTorque)");
}

}  // namespace

void expose_control(nb::module_& m) {
  nb::class_<Admittance>(m, "Admittance", "dqa::Admittance: the DQ-log admittance step (eq. 18) with its state inside")
      .def(
          "__init__",
          [](Admittance* self, const In2& ad, const In2& bd, const In2& a_low, const In2& m_inv) {
            Mat12 A;
            Mat12x6 B;
            Mat6x12 Al;
            Mat6 Mi;
            load2(A, ad, 12, 12, "ad");
            load2(B, bd, 12, 6, "bd");
            load2(Al, a_low, 6, 12, "a_low");
            load2(Mi, m_inv, 6, 6, "m_inv");
            new (self) Admittance(A, B, Al, Mi);
          },
          nb::arg("ad"), nb::arg("bd"), nb::arg("a_low"), nb::arg("m_inv"))
      .def_prop_ro(
          "state", [](nb::handle h) { return view(nb::cast<Admittance&>(h).state().data(), 12, h); },
          "[y; ẏ], a view of the C++ state (12,)")
      .def_prop_ro(
          "x_c", [](nb::handle h) { return view(nb::cast<Admittance&>(h).x_c().data(), 8, h); },
          "the last x_c (vec8), a view of the C++ state")
      .def_prop_rw("sign", &Admittance::sign, &Admittance::set_sign)
      .def(
          "step",
          [](Admittance& a, const In1& x_d, const In1& x_d_dot, const In1& x_d_ddot, const In1& r_eff,
             const In1& wrench) {
            Vec8 xd, xdd, xddd;
            Vec4 r;
            Vec6 w;
            load1(xd, x_d, 8, "x_d");
            load1(xdd, x_d_dot, 8, "x_d_dot");
            load1(xddd, x_d_ddot, 8, "x_d_ddot");
            load1(r, r_eff, 4, "r_eff");
            load1(w, wrench, 6, "wrench");
            a.step(xd, xdd, xddd, r, w);
            return nb::make_tuple(new_array(a.xc().data(), {3, 8}), new_array(a.wrench_c().data(), {6}),
                                  new_array(a.state_before().data(), {12}));
          },
          nb::arg("x_d").noconvert(), nb::arg("x_d_dot").noconvert(), nb::arg("x_d_ddot").noconvert(),
          nb::arg("r_eff").noconvert(), nb::arg("wrench").noconvert(),
          "(x_d, x_d_dot, x_d_ddot, r_eff, wrench) -> (rows x_c, ẋ_c, ẍ_c (3, 8), wrench_c (6,), [y; ẏ] before (12,))");

  bind_inner<7>(m, "InnerLoop7", "ClosedLoop7");
  bind_inner<Eigen::Dynamic>(m, "InnerLoopX", "ClosedLoopX");

  m.def(
      "saturate",
      [](const In1& tau, const In1& tau_max, Counts per_joint) {
        const int n = static_cast<int>(tau.shape(0));
        Eigen::VectorXd t(n), tm(n), out(n);
        load1(t, tau, n, "tau");
        load1(tm, tau_max, n, "tau_max");
        if (static_cast<int>(per_joint.shape(0)) != n) bad_shape("per_joint", "(n,)");
        bool finite = true;
        const bool clipped = saturate(t.data(), tm.data(), n, out.data(), per_joint.data(), finite);
        return nb::make_tuple(new_array(out.data(), {static_cast<size_t>(n)}), clipped, finite);
      },
      nb::arg("tau"), nb::arg("tau_max"), nb::arg("per_joint").noconvert(),
      "(tau, tau_max, per_joint) -> (τ clipped to ±τ_max, any clipped, τ finite); per_joint (int64) counts the "
      "clipped joints in place; a non-finite τ is returned unclipped and counts nothing");
  m.def("row_width", [](int n, int kind) { return row_width(n, static_cast<InnerKind>(kind)); },
        "doubles in one log row of ClosedLoop (n joints, kind 0/1/2)");
  m.def(
      "theta_functions",
      [](double s) {
        double a, b, c;
        theta_functions(s, a, b, c);
        return nb::make_tuple(a, b, c);
      },
      "(Θ(s), f(s), f'(s)/s) of the admittance step");
  m.def(
      "exp_and_derivatives",
      [](const In1& y, const In1& y_dot, const In1& y_ddot) {
        Vec6 a, b, c;
        load1(a, y, 6, "y");
        load1(b, y_dot, 6, "y_dot");
        load1(c, y_ddot, 6, "y_ddot");
        Mat3x8 out;
        exp_and_derivatives(a, b, c, out);
        return new_array(out.data(), {3, 8});
      },
      "rows: vec8 of exp(y), Q8 ẏ, Q̇8 ẏ + Q8 ÿ");
  m.def(
      "rotate_wrench",
      [](const In1& q, const In1& w) {
        Vec4 a;
        Vec6 b;
        load1(a, q, 4, "q");
        load1(b, w, 6, "w");
        const Vec6 out = rotate_wrench(a, b);
        return new_array(out.data(), {6});
      },
      "[r f r*; r m r*] for q = vec4 r, w = [f; m]");
  m.def(
      "gamma_log",
      [](const In1& y, const In1& w) {
        Vec6 a, b;
        load1(a, y, 6, "y");
        load1(b, w, 6, "wrench_c");
        const Vec6 out = gamma_log(a, b);
        return new_array(out.data(), {6});
      },
      "Γ_log = G_logᵀ(exp y) ς (eq. 17)");
  m.def(
      "pinv",
      [](const In2& J, double rcond, double dls_epsilon, double dls_lambda_max) {
        const int n = static_cast<int>(J.shape(1));
        Terms<Eigen::Dynamic> t(n);
        load2(t.J, J, 8, n, "J");
        PosePinv<Eigen::Dynamic> p(n);
        MatN8<Eigen::Dynamic> out(n, 8);
        const double lam2 = p.compute(t.J, PinvOptions{rcond, dls_epsilon, dls_lambda_max}, out);
        Eigen::Matrix<double, Eigen::Dynamic, 8, Eigen::RowMajor> rm = out;
        return nb::make_tuple(new_array(rm.data(), {static_cast<size_t>(n), 8}), lam2);
      },
      "(J (8, n), rcond, dls_epsilon, dls_lambda_max) -> (J⁺ (n, 8), λ²): the inner loops' pseudoinverse");
}

}  // namespace dqa::py
