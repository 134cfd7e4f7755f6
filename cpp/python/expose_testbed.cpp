// Bindings of the testbed's per-step kernels (sensors.hpp, estimator.hpp, safety.hpp) as the
// submodule dqadmittance._core.testbed, for dqadmittance.sim (mujoco_plant, estimator, safety).
// The Python classes use the Eigen::Dynamic instantiations (any n); a C++ loop uses N = 7.
// Array arguments must be float64, C-contiguous, 1-D (2-D where stated): no silent copies
// (noconvert; the Python callers pass such arrays). Results are new NumPy arrays.
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/nanobind.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "dqadmittance/estimator.hpp"
#include "dqadmittance/safety.hpp"
#include "dqadmittance/sensors.hpp"
#include "expose.hpp"

namespace nb = nanobind;

namespace dqa::py {
namespace {

constexpr int Dyn = Eigen::Dynamic;
using In = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using In2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Out = nb::ndarray<nb::numpy, double, nb::ndim<1>>;
using View = nb::ndarray<nb::numpy, const double, nb::ndim<1>>;

/// a read-only NumPy view of an object's buffer (kept alive by the view: reference_internal);
/// taken once, it shows every later step's values without a new array per step
template <class V>
View view_of(const V& v) {
  return View(v.data(), {static_cast<size_t>(v.size())}, nb::handle());
}

/// a new NumPy array holding a copy of v[0..n)
Out copy_out(const double* v, size_t n) {
  double* p = new double[n];
  std::memcpy(p, v, n * sizeof(double));
  nb::capsule owner(p, [](void* q) noexcept { delete[] static_cast<double*>(q); });
  return Out(p, {n}, owner);
}
template <class V>
Out copy_out(const V& v) {
  return copy_out(v.data(), static_cast<size_t>(v.size()));
}

void need(const In& a, size_t n, const char* what) {
  if (a.shape(0) < n)
    throw nb::value_error((std::string(what) + " needs at least " + std::to_string(n) + " values, got " +
                           std::to_string(a.shape(0))).c_str());
}
void exactly(const In& a, size_t n, const char* what) {
  if (a.shape(0) != n)
    throw nb::value_error((std::string(what) + " must have shape (" + std::to_string(n) + ",), got (" +
                           std::to_string(a.shape(0)) + ",)").c_str());
}

Vec3 vec3(const In& a, const char* what) {
  exactly(a, 3, what);
  return Vec3(a.data()[0], a.data()[1], a.data()[2]);
}
Vec6 vec6(const In& a, const char* what) {
  exactly(a, 6, what);
  Vec6 v;
  for (int i = 0; i < 6; ++i) v[i] = a.data()[i];
  return v;
}

using Sensor = SensorModel<Dyn>;
using Estimator = BackwardDifference<Dyn>;
using Monitor = JointMonitor<Dyn>;
using Guard = SensorGuard<Dyn>;

nb::tuple sensor_result(const Sensor& s) {
  return nb::make_tuple(copy_out(s.q()), copy_out(s.wrench()), copy_out(s.true_wrench()));
}
constexpr auto internal = nb::rv_policy::reference_internal;

}  // namespace

void expose_testbed(nb::module_& root) {
  nb::module_ m = root.def_submodule("testbed", "the simulated testbed's per-step kernels (sensors, estimator, safety)");

  m.def(
      "ft_wrench",
      [](const In& xmat, const In& sensordata, int fa, int ta, const In& tool_weight, double c) {
        exactly(xmat, 9, "xmat");
        if (fa < 0 || ta < 0) throw nb::value_error("sensor addresses must be >= 0");
        need(sensordata, static_cast<size_t>(std::max(fa, ta) + 3), "sensordata");
        Vec6 w;
        ft_wrench(xmat.data(), sensordata.data() + fa, sensordata.data() + ta, vec3(tool_weight, "tool_weight"), c, w);
        return copy_out(w);
      },
      nb::arg("xmat").noconvert(), nb::arg("sensordata").noconvert(), nb::arg("fa"), nb::arg("ta"),
      nb::arg("tool_weight").noconvert(), nb::arg("c"),
      "Wrench of the environment on the effector, sensor frame, the tool's weight removed (sensors.hpp).");

  m.def(
      "clip_finite",
      [](const In& tau, const In& tau_max) {
        exactly(tau_max, tau.shape(0), "tau_max");
        const size_t n = tau.shape(0);
        double* p = new double[n]();
        nb::capsule owner(p, [](void* q) noexcept { delete[] static_cast<double*>(q); });
        const bool finite = clip_finite(static_cast<int>(n), tau.data(), tau_max.data(), p);
        return nb::make_tuple(Out(p, {n}, owner), finite);
      },
      nb::arg("tau").noconvert(), nb::arg("tau_max").noconvert(),
      "(tau clipped to +-tau_max (new array), tau finite): the plant's own motor limit.");

  nb::class_<Sensor>(m, "SensorModel", "Encoders + F/T sensor reading of the MuJoCo testbed (sensors.hpp).")
      .def(
          "__init__",
          [](Sensor* self, int n, double enc_noise, double enc_res, const In& tool_weight, double tool_com_z,
             const In& bias, const In& ft_std, double alpha, int site, int fa, int ta) {
            SensorParams p;
            p.encoder_noise = enc_noise;
            p.encoder_resolution = enc_res;
            p.tool_weight = vec3(tool_weight, "tool_weight");
            p.tool_com_z = tool_com_z;
            p.ft_bias = vec6(bias, "ft_bias");
            p.ft_std = vec6(ft_std, "ft_std");
            p.ft_alpha = alpha;
            p.site = site;
            p.force_adr = fa;
            p.torque_adr = ta;
            new (self) Sensor(n, p);
          },
          nb::arg("n"), nb::arg("encoder_noise"), nb::arg("encoder_resolution"), nb::arg("tool_weight").noconvert(),
          nb::arg("tool_com_z"), nb::arg("ft_bias").noconvert(), nb::arg("ft_std").noconvert(), nb::arg("ft_alpha"),
          nb::arg("site") = 0, nb::arg("force_adr") = 0, nb::arg("torque_adr") = 0)
      .def_prop_ro("n", &Sensor::n)
      .def_prop_ro("normals_per_reading", &Sensor::normals_per_reading)
      .def_prop_ro("filter_started", &Sensor::filter_started)
      .def_prop_ro("filter_state", [](const Sensor& s) { return copy_out(s.filter_state()); }, nb::rv_policy::move)
      .def("reset", &Sensor::reset, "restart the F/T low-pass")
      .def(
          "read_mjdata",
          [](Sensor& s, std::uintptr_t address, const In& normals) {
            need(normals, static_cast<size_t>(s.normals_per_reading()), "normals");
            s.read(reinterpret_cast<const mjData*>(address), normals.data());
          },
          nb::arg("data_address"), nb::arg("normals").noconvert(),
          "One reading from the mjData at `data_address` (mujoco.MjData._address, after mj_forward; the caller "
          "keeps that MjData alive): the results are in the views q, wrench, true_wrench.")
      .def_prop_ro("q", [](const Sensor& s) { return view_of(s.q()); }, internal, "view: encoder reading [rad]")
      .def_prop_ro("wrench", [](const Sensor& s) { return view_of(s.wrench()); }, internal, "view: F/T reading")
      .def_prop_ro("true_wrench", [](const Sensor& s) { return view_of(s.true_wrench()); }, internal,
                   "view: the noise-free, unfiltered wrench")
      .def(
          "read",
          [](Sensor& s, const In& qpos, const In& xmat, const In& sensordata, const In& normals) {
            need(qpos, static_cast<size_t>(s.n()), "qpos");
            exactly(xmat, 9, "xmat");
            const SensorParams& p = s.params();
            need(sensordata, static_cast<size_t>(std::max(p.force_adr, p.torque_adr) + 3), "sensordata");
            need(normals, static_cast<size_t>(s.normals_per_reading()), "normals");
            s.read(qpos.data(), xmat.data(), sensordata.data(), normals.data());
            return sensor_result(s);
          },
          nb::arg("qpos").noconvert(), nb::arg("xmat").noconvert(), nb::arg("sensordata").noconvert(),
          nb::arg("normals").noconvert(), "One reading from raw arrays: (q, w, w_true).");

  nb::class_<Estimator>(m, "BackwardDifference", "Backward-difference velocity estimator (estimator.hpp).")
      .def(nb::init<int, double, double>(), nb::arg("n"), nb::arg("Ts"), nb::arg("alpha") = 0.0)
      .def_prop_ro("n", &Estimator::n)
      .def_prop_ro("started", &Estimator::started)
      .def("reset", &Estimator::reset)
      .def(
          "update",
          [](Estimator& e, const In& q) {
            exactly(q, static_cast<size_t>(e.n()), "q");
            e.update(q.data());
          },
          nb::arg("q").noconvert(), "take q [rad]; the results are in the views q, dq, ddq")
      .def_prop_ro("q", [](const Estimator& e) { return view_of(e.q()); }, internal, "view: the last sample [rad]")
      .def_prop_ro("dq", [](const Estimator& e) { return view_of(e.dq()); }, internal, "view: dq [rad/s]")
      .def_prop_ro("ddq", [](const Estimator& e) { return view_of(e.ddq()); }, internal, "view: ddq [rad/s^2]");

  nb::class_<Monitor>(m, "JointMonitor", "True joint-state monitor (safety.hpp).")
      .def(
          "__init__",
          [](Monitor* self, const In& q_min, const In& q_max, const In& qd_max, double factor, bool reflex, double margin) {
            using M = Eigen::Map<const Eigen::VectorXd>;
            const auto n = static_cast<Eigen::Index>(q_min.shape(0));
            exactly(q_max, q_min.shape(0), "q_max");
            exactly(qd_max, q_min.shape(0), "qd_max");
            new (self) Monitor(M(q_min.data(), n), M(q_max.data(), n), M(qd_max.data(), n), factor, reflex, margin);
          },
          nb::arg("q_min").noconvert(), nb::arg("q_max").noconvert(), nb::arg("qd_max").noconvert(),
          nb::arg("speed_bound_factor"), nb::arg("speed_reflex"), nb::arg("limit_margin"))
      .def("reset", &Monitor::reset)
      .def(
          "check",
          [](Monitor& mon, const In& q, const In& dq) {
            exactly(q, static_cast<size_t>(mon.n()), "q");
            exactly(dq, static_cast<size_t>(mon.n()), "dq");
            return static_cast<int>(mon.check(q.data(), dq.data()));
          },
          nb::arg("q").noconvert(), nb::arg("dq").noconvert(),
          "0 ok, 1 non-finite state, 2 speed beyond the bound, 3 speed reflex")
      .def_prop_ro("ratio", &Monitor::ratio)
      .def_prop_ro("joint", &Monitor::joint)
      .def_prop_ro("at_limit", &Monitor::at_limit)
      .def_prop_ro("overspeed_steps", &Monitor::overspeed_steps)
      .def_prop_ro("limit_steps", &Monitor::limit_steps)
      .def_prop_ro("max_speed_ratio", &Monitor::max_speed_ratio);

  nb::class_<Guard>(m, "SensorGuard", "Sensor fault injection and plausibility checks (safety.hpp).")
      .def(
          "__init__",
          [](Guard* self, int n, const In2& limits, int hold_max, const In2& faults) {
            if (limits.shape(0) != 4) throw nb::value_error("limits must be 4 x (n + 6)");
            Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> lim(
                limits.data(), 4, static_cast<Eigen::Index>(limits.shape(1)));
            if (faults.shape(0) > 0 && faults.shape(1) != 5)
              throw nb::value_error("faults must be (m, 5): kind, k_start, k_end, channel (-1: all), magnitude");
            std::vector<FaultWindow> table(faults.shape(0));
            for (size_t f = 0; f < table.size(); ++f) {
              const double* row = faults.data() + 5 * f;
              table[f].kind = static_cast<FaultKind>(static_cast<int>(row[0]));
              table[f].k_start = static_cast<std::int64_t>(row[1]);
              table[f].k_end = static_cast<std::int64_t>(row[2]);
              table[f].channel = static_cast<int>(row[3]);
              table[f].magnitude = row[4];
            }
            new (self) Guard(n, Eigen::MatrixXd(lim), hold_max, table);
          },
          nb::arg("n"), nb::arg("limits").noconvert(), nb::arg("hold_max"), nb::arg("faults").noconvert())
      .def("reset", &Guard::reset)
      .def_prop_ro("hold_max", &Guard::hold_max)
      .def(
          "read",
          [](Guard& g, const In& q, const In& w, std::int64_t k) {
            exactly(q, static_cast<size_t>(g.n()), "q");
            exactly(w, 6, "w");
            return g.read(q.data(), w.data(), k);
          },
          nb::arg("q").noconvert(), nb::arg("w").noconvert(), nb::arg("k"),
          "inject the faults of reading k and check it: the result bits (0: passed on unchanged)")
      .def_prop_ro("q_out", [](const Guard& g) { return copy_out(g.q_out()); }, nb::rv_policy::move)
      .def_prop_ro("w_out", [](const Guard& g) { return copy_out(g.w_out()); }, nb::rv_policy::move)
      .def_prop_ro("good", [](const Guard& g) { return copy_out(g.good()); }, nb::rv_policy::move)
      .def(
          "event",
          [](const Guard& g, int sensor) {
            if (sensor != 0 && sensor != 1) throw nb::value_error("sensor must be 0 (encoders) or 1 (F/T)");
            const ChannelEvent& e = sensor == 0 ? g.encoder_event() : g.ft_event();
            return nb::make_tuple(e.channel, e.value, static_cast<int>(e.why), e.held_before);
          },
          nb::arg("sensor"), "(channel, value, why, held before) of the sensor's event in the last read");

  m.attr("FAULT_FT_SPIKE") = static_cast<int>(FaultKind::FtSpike);
  m.attr("FAULT_FT_DROPOUT") = static_cast<int>(FaultKind::FtDropout);
  m.attr("FAULT_FT_BIAS_STEP") = static_cast<int>(FaultKind::FtBiasStep);
  m.attr("FAULT_ENCODER_GLITCH") = static_cast<int>(FaultKind::EncoderGlitch);
  m.attr("FAULT_ENCODER_FREEZE") = static_cast<int>(FaultKind::EncoderFreeze);
  m.attr("ENC_HELD") = static_cast<int>(kEncoderHeld);
  m.attr("FT_HELD") = static_cast<int>(kFtHeld);
  m.attr("ENC_FAULT") = static_cast<int>(kEncoderFault);
  m.attr("FT_FAULT") = static_cast<int>(kFtFault);
  m.attr("INJECTED") = static_cast<int>(kInjected);
  m.attr("WHY_NONFINITE") = static_cast<int>(Implausible::NonFinite);
  m.attr("WHY_RANGE") = static_cast<int>(Implausible::OutOfRange);
  m.attr("WHY_JUMP") = static_cast<int>(Implausible::Jump);
  m.attr("MONITOR_OK") = static_cast<int>(MonitorStatus::Ok);
  m.attr("MONITOR_NON_FINITE") = static_cast<int>(MonitorStatus::NonFinite);
  m.attr("MONITOR_SPEED_BOUND") = static_cast<int>(MonitorStatus::SpeedBound);
  m.attr("MONITOR_SPEED_REFLEX") = static_cast<int>(MonitorStatus::SpeedReflex);
}

}  // namespace dqa::py
