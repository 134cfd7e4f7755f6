// Bindings of the trial family: the MuJoCo plant (plant.hpp) on the mjModel / mjData of a Python
// mujoco.MjModel / MjData (their raw pointers, `_address`), the ideal plant (ideal_plant.hpp), and
// the whole trial loop (trial.hpp): _core.run_trial_loop, called by dqadmittance.sim.trial._CoreLoop.
// The testbed parts (SensorModel, SensorGuard, BackwardDifference, JointMonitor) are the very C++
// objects the Python objects hold (the step-0 reading, the guard's good values and the monitor's
// counters continue, and are left where the Python loop would leave them). The model terms
// (RobotModel<7> from the exported Pinocchio model, as robots/core_model.py builds it), the
// admittance and the inner loop are built here from the Python objects' numbers and state, and
// their state (admittance [y; ẏ], x_c; the inner loop's ∫ and â) is handed back.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <tuple>
#include <vector>

#include <nanobind/stl/string.h>

#include <string>

#include "dqadmittance/closed_loop.hpp"
#include "dqadmittance/estimator.hpp"
#include "dqadmittance/ideal_plant.hpp"
#include "dqadmittance/model.hpp"
#include "dqadmittance/plant.hpp"
#include "dqadmittance/safety.hpp"
#include "dqadmittance/sensors.hpp"
#include "dqadmittance/trial.hpp"
#include "expose.hpp"
#include "model_spec.hpp"

namespace nb = nanobind;

namespace dqa::py {
namespace {

using CArray1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using CArray2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

template <class T>
T* address_of(const nb::handle& obj, const char* what) {
  if (!nb::hasattr(obj, "_address")) throw std::invalid_argument(std::string(what) + " must be a mujoco object with _address");
  auto p = nb::cast<std::uintptr_t>(obj.attr("_address"));
  if (p == 0) throw std::invalid_argument(std::string(what) + " has a null _address");
  return reinterpret_cast<T*>(p);
}

/// A MujocoPlant holding the Python objects whose memory it steps.
struct PyPlant {
  nb::object model_obj, data_obj;
  MujocoPlant plant;
  PyPlant(nb::object m, nb::object d, MujocoPlantConfig cfg)
      : model_obj(m), data_obj(d), plant(address_of<mjModel>(m, "model"), address_of<mjData>(d, "data"), std::move(cfg)) {}
};

using PayloadTuple = std::tuple<int, int, double, CArray1, std::int64_t, std::int64_t>;
using StateTuple = std::tuple<std::int64_t, int, bool, std::int64_t>;

MujocoPlantConfig make_config(int n, int substeps, double Ts, CArray1 tau_max, int site, int tool,
                              std::optional<PayloadTuple> payload, CArray2 pushes) {
  MujocoPlantConfig c;
  c.n = n;
  c.substeps = substeps;
  c.Ts = Ts;
  if (static_cast<int>(tau_max.shape(0)) != n) throw std::invalid_argument("tau_max must have n values");
  c.tau_max.assign(tau_max.data(), tau_max.data() + n);
  c.site = site;
  c.tool = tool;
  if (payload) {
    auto& [body, geom, mass, inertia, k_on, k_off] = *payload;
    if (inertia.shape(0) != 3) throw std::invalid_argument("payload inertia must have 3 values");
    c.payload.body = body;
    c.payload.geom = geom;
    c.payload.mass = mass;
    for (int i = 0; i < 3; ++i) c.payload.inertia[i] = inertia.data()[i];
    c.payload.k_on = k_on;
    c.payload.k_off = k_off;
  }
  if (pushes.shape(0) > 0 && pushes.shape(1) != 13) throw std::invalid_argument("pushes must be (m, 13)");
  for (size_t i = 0; i < pushes.shape(0); ++i) {
    const double* r = pushes.data() + 13 * i;
    PushProfile p;
    p.kind = static_cast<int>(r[0]);
    p.t = r[1];
    p.end = r[2];
    p.effector = r[3] != 0.0;
    p.rise = r[4];
    p.freq = r[5];
    p.width = r[6];
    for (int j = 0; j < 6; ++j) p.fm[j] = r[7 + j];
    c.pushes.push_back(p);
  }
  return c;
}

template <class T>
nb::ndarray<nb::numpy, double, nb::ndim<1>> copy_out(const T* p, size_t n) {
  double* buf = new double[n];
  for (size_t i = 0; i < n; ++i) buf[i] = p[i];
  nb::capsule owner(buf, [](void* q) noexcept { delete[] static_cast<double*>(q); });
  return nb::ndarray<nb::numpy, double, nb::ndim<1>>(buf, {n}, owner);
}

constexpr int Dyn = Eigen::Dynamic;
using A1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using A2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using W2 = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Counts = nb::ndarray<std::int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Out = nb::ndarray<nb::numpy, double, nb::ndim<1>>;

void need(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

template <class V>
Out copy_vec(const V& v) {
  const size_t n = static_cast<size_t>(v.size());
  double* p = new double[n];
  for (size_t i = 0; i < n; ++i) p[i] = v[i];
  nb::capsule owner(p, [](void* q) noexcept { delete[] static_cast<double*>(q); });
  return Out(p, {n}, owner);
}

template <class V>
void load(V& dst, const A1& a, Eigen::Index n, const char* what) {
  need(static_cast<Eigen::Index>(a.shape(0)) == n, std::string(what) + " must have " + std::to_string(n) + " values");
  for (Eigen::Index i = 0; i < n; ++i) dst[i] = a.data()[i];
}

template <class M>
void load_mat(M& dst, const A2& a, const char* what) {
  need(static_cast<Eigen::Index>(a.shape(0)) == dst.rows() && static_cast<Eigen::Index>(a.shape(1)) == dst.cols(),
       std::string(what) + " has the wrong shape");
  for (Eigen::Index r = 0; r < dst.rows(); ++r)
    for (Eigen::Index c = 0; c < dst.cols(); ++c) dst(r, c) = a.data()[r * dst.cols() + c];
}

/// ModelSpec from the keyword arguments of robots.core_model.model_spec (the arrays of
/// _core.RobotModel7; spec_from_arrays checks their shapes).
ModelSpec model_spec(const nb::dict& kw) {
  auto arr = [&](const char* key) { return nb::cast<CArray>(kw[key]); };
  return spec_from_arrays(nb::cast<std::vector<int>>(kw["joint_types"]), arr("axes"), arr("rotations"),
                          arr("translations"), arr("masses"), arr("levers"), arr("inertias"), arr("armature"),
                          arr("gravity"), arr("effector_rotation"), arr("effector_translation"), {},
                          kw.contains("name") ? nb::cast<std::string>(kw["name"]) : std::string("arm"));
}

/// The ideal plant with the model it integrates (the plant's robot and armature).
struct PyIdealPlant {
  RobotModel<7> model;
  IdealPlant<7> plant;
  PyIdealPlant(const ModelSpec& spec, double Ts, int substeps)
      : model(spec), plant(model.pinocchio_model(), Ts, substeps) {}
};

InnerParams<7> inner_params(const nb::dict& kw) {
  InnerParams<7> p(7);
  p.kind = static_cast<InnerKind>(nb::cast<int>(kw["kind"]));
  p.Ts = nb::cast<double>(kw["Ts"]);
  load(p.kp, nb::cast<A1>(kw["kp"]), 7, "kp");
  load(p.kd, nb::cast<A1>(kw["kd"]), 7, "kd");
  load(p.ki, nb::cast<A1>(kw["ki"]), 7, "ki");
  load(p.integral_limit, nb::cast<A1>(kw["integral_limit"]), 8, "integral_limit");
  p.pinv = PinvOptions{nb::cast<double>(kw["rcond"]), nb::cast<double>(kw["dls_epsilon"]),
                       nb::cast<double>(kw["dls_lambda_max"])};
  p.null_space_damping = nb::cast<double>(kw["null_space_damping"]);
  p.alpha = nb::cast<double>(kw["alpha"]);
  load(p.L, nb::cast<A1>(kw["L"]), 7, "L");
  load(p.Lambda, nb::cast<A1>(kw["Lambda"]), 7, "Lambda");
  p.fig3 = nb::cast<bool>(kw["fig3"]);
  p.conditioning = nb::cast<bool>(kw["conditioning"]);
  p.rate_limit = nb::cast<double>(kw["rate_limit"]);
  p.clip_to_region = nb::cast<bool>(kw["clip_to_region"]);
  return p;
}

/// terms() through RobotModel<7> (the Trial's Model part)
struct ModelPart {
  RobotModel<7>& m;
  Status terms(const VecN<7>& q, const VecN<7>& dq, Terms<7>& t) { return m.terms(q, dq, t); }
};

template <class PlantT, class SensorT>
nb::dict run(PlantT& plant, SensorT& sensor, SensorGuard<Dyn>& guard, BackwardDifference<Dyn>& est, RobotModel<7>& rm,
             Admittance& adm, InnerLoop<7>& inner, const VecN<7>& tau_max, Counts counts, JointMonitor<Dyn>& mon,
             TrialBuffers& b, const A1& q0, const A1& w0, nb::object progress, std::int64_t chunk) {
  ClosedLoop<7> control(adm, inner, tau_max);
  control.set_saturation_counts(counts.data());
  need(control.width() == b.row_width, "rows must have the control step's row width");
  ModelPart model{rm};
  Trial<7, PlantT, SensorT, SensorGuard<Dyn>, BackwardDifference<Dyn>, ModelPart, ClosedLoop<7>, JointMonitor<Dyn>> t(
      plant, sensor, guard, est, model, control, mon, b);
  t.start(q0.data(), w0.data());
  while (!t.finished()) {
    {
      nb::gil_scoped_release release;
      t.run(chunk);
    }
    if (PyErr_CheckSignals() != 0) throw nb::python_error();  // Ctrl-C: KeyboardInterrupt
    if (progress.is_valid() && !progress.is_none()) progress(t.rows());
  }
  nb::dict r;
  r["rows"] = t.rows();
  r["measures"] = t.measures();
  r["stop"] = static_cast<int>(t.stop());
  r["stop_step"] = t.stop_step();
  r["saturated_steps"] = t.saturated_steps();
  r["last_saturated"] = t.last_saturated();
  r["sensor_events"] = t.sensor_events();
  r["encoder_held"] = t.encoder_held();
  r["ft_held"] = t.ft_held();
  nb::list events;
  for (int i = 0; i < t.listed(); ++i) {
    const HeldEvent& e = t.event(i);
    events.append(nb::make_tuple(e.step, e.sensor, e.channel, e.value, e.why));
  }
  r["first_events"] = events;
  r["stop_q"] = copy_vec(t.stop_q());
  r["stop_dq"] = copy_vec(t.stop_dq());
  r["stop_x"] = copy_vec(t.stop_x());
  r["stop_wrench"] = copy_vec(t.stop_wrench());
  r["stop_tau"] = copy_vec(t.stop_tau());
  r["stop_sensor"] = t.stop_sensor();
  r["q_true"] = copy_vec(t.q_true());
  r["dq_true"] = copy_vec(t.dq_true());
  r["integral"] = copy_vec(inner.integral());
  r["a_hat"] = copy_vec(inner.a_hat());
  r["adm_state"] = copy_vec(adm.state());
  r["adm_x_c"] = copy_vec(adm.x_c());
  return r;
}

}  // namespace

void expose_trial(nb::module_& m) {
  nb::class_<PyPlant>(m, "MujocoPlant",
                      "The testbed's MuJoCo plant in the compiled core (cpp/include/dqadmittance/plant.hpp) on the "
                      "memory of a Python mujoco.MjModel / MjData (kept alive). Made by "
                      "dqadmittance.sim.mujoco_plant.MujocoPlant.core_plant().")
      .def(
          "__init__",
          [](PyPlant* self, nb::object model, nb::object data, int n, int substeps, double Ts, CArray1 tau_max, int site,
             int tool, std::optional<PayloadTuple> payload, CArray2 pushes, StateTuple state) {
            new (self) PyPlant(model, data, make_config(n, substeps, Ts, tau_max, site, tool, payload, pushes));
            auto [steps, attached, forwarded, push_step] = state;
            self->plant.set_state(steps, attached, forwarded, push_step);
          },
          nb::arg("model"), nb::arg("data"), nb::kw_only(), nb::arg("n"), nb::arg("substeps"), nb::arg("Ts"),
          nb::arg("tau_max"), nb::arg("site"), nb::arg("tool"), nb::arg("payload").none(), nb::arg("pushes"),
          nb::arg("state"))
      .def(
          "measure", [](PyPlant& p) { p.plant.measure(); },
          "The MuJoCo part of MujocoPlant.measure(): payload schedule, pushes, mj_forward with the sensors.")
      .def(
          "apply",
          [](PyPlant& p, CArray1 tau) {
            const int n = p.plant.n();
            if (static_cast<int>(tau.shape(0)) != n) throw std::invalid_argument("tau must have n values");
            std::vector<double> out(n);
            const PlantStatus s = p.plant.apply(tau.data(), out.data());
            return std::make_tuple(static_cast<int>(s), copy_out(out.data(), n));
          },
          nb::arg("tau"),
          "MujocoPlant.apply(tau): (status 0 ok | 1 non-finite torque | 2 unstable, the applied torque). "
          "Status 2: see unstable_warnings.")
      .def(
          "hold",
          [](PyPlant& p, CArray1 tau, std::int64_t steps) {
            const int n = p.plant.n();
            if (static_cast<int>(tau.shape(0)) != n) throw std::invalid_argument("tau must have n values");
            std::vector<double> in(tau.data(), tau.data() + n), out(n);
            std::int64_t done = 0;
            {
              nb::gil_scoped_release release;
              for (; done < steps; ++done) {
                p.plant.measure();
                if (p.plant.apply(in.data(), out.data()) != PlantStatus::Ok) break;
              }
            }
            return done;
          },
          nb::arg("tau"), nb::arg("steps"),
          "measure() + apply(tau) for `steps` periods in C++, the GIL released (the MuJoCo-only floor of a "
          "trial: benchmarks/bench_trial.py); returns the periods done (fewer if the plant refused or diverged)")
      .def_prop_ro("unstable_warnings", [](const PyPlant& p) { return p.plant.unstable_warnings(); },
                   "bit i: the i-th of mjWARN_BADQACC, BADQPOS, BADQVEL has fired")
      .def_prop_ro("push_wrench", [](const PyPlant& p) { return copy_out(p.plant.push_wrench(), 6); }, nb::rv_policy::move,
                   "the pushes' wrench [f; m] at the last measure(), sensor frame (6,)")
      .def_prop_ro("state", [](const PyPlant& p) {
        return std::make_tuple(p.plant.steps(), p.plant.attached(), p.plant.forwarded(), p.plant.push_step());
      }, "(steps, attached (-1: not synced), forwarded, push_step)");

  nb::class_<PyIdealPlant>(m, "IdealPlant",
                           "The ideal plant in the compiled core (ideal_plant.hpp): RK4 on Pinocchio's ABA of the "
                           "plant's robot (a model spec as robots.core_model.model_spec gives), no pushes")
      .def(
          "__init__",
          [](PyIdealPlant* self, nb::dict spec, double Ts, int substeps) {
            new (self) PyIdealPlant(model_spec(spec), Ts, substeps);
          },
          nb::arg("spec"), nb::arg("Ts"), nb::arg("substeps"))
      .def(
          "set_state",
          [](PyIdealPlant& p, std::int64_t steps, const A1& q, const A1& dq) {
            need(q.shape(0) == 7 && dq.shape(0) == 7, "q and dq must have 7 values");
            p.plant.set_state(steps, q.data(), dq.data());
          },
          nb::arg("steps"), nb::arg("q"), nb::arg("dq"))
      .def(
          "apply",
          [](PyIdealPlant& p, const A1& tau) {
            need(tau.shape(0) == 7, "tau must have 7 values");
            double out[7];
            p.plant.apply(tau.data(), out);
          },
          nb::arg("tau"))
      .def_prop_ro("steps", [](const PyIdealPlant& p) { return p.plant.steps(); })
      .def_prop_ro("q", [](const PyIdealPlant& p) { return copy_vec(Eigen::Map<const VecN<7>>(p.plant.qpos())); },
                   nb::rv_policy::move)
      .def_prop_ro("dq", [](const PyIdealPlant& p) { return copy_vec(Eigen::Map<const VecN<7>>(p.plant.qvel())); },
                   nb::rv_policy::move);

  m.def(
      "run_trial_loop",
      [](nb::object plant, nb::object sensor, SensorGuard<Dyn>& guard, BackwardDifference<Dyn>& est, nb::dict model,
         nb::dict adm_kw, nb::dict inner_kw, const A1& integral, const A1& a_hat, const A1& tau_max, Counts counts,
         JointMonitor<Dyn>& mon, W2 rows, std::optional<W2> push_log, const A2& normals, std::optional<A2> x_d,
         std::optional<A2> x_d_dot, std::optional<A2> x_d_ddot, const A1& x_d_const, const A1& q0, const A1& w0,
         nb::object progress, std::int64_t chunk) {
        const std::int64_t T = static_cast<std::int64_t>(rows.shape(0));
        need(est.n() == 7 && guard.n() == 7 && mon.n() == 7, "the trial loop is built for 7 joints");
        need(counts.shape(0) == 7 && q0.shape(0) == 7 && w0.shape(0) == 6, "counts (7,), q0 (7,), w0 (6,)");
        need(chunk >= 1, "chunk must be >= 1");
        TrialBuffers b;
        b.steps = T;
        b.rows = rows.data();
        b.row_width = static_cast<int>(rows.shape(1));
        if (push_log) {
          need(push_log->shape(0) == static_cast<size_t>(T) && push_log->shape(1) == 6, "push_log must be (T, 6)");
          b.push_log = push_log->data();
        }
        need(normals.shape(0) >= static_cast<size_t>(T), "normals must have a row per step");
        b.normals = normals.data();
        b.normals_cols = static_cast<int>(normals.shape(1));
        if (x_d) {
          need(x_d_dot && x_d_ddot, "x_d needs x_d_dot and x_d_ddot");
          for (const A2* a : {&*x_d, &*x_d_dot, &*x_d_ddot})
            need(a->shape(0) == static_cast<size_t>(T) && a->shape(1) == 8, "the reference tables must be (T, 8)");
          b.x_d = x_d->data();
          b.x_d_dot = x_d_dot->data();
          b.x_d_ddot = x_d_ddot->data();
        }
        load(b.x_d_const, x_d_const, 8, "x_d_const");
        RobotModel<7> rm(model_spec(model));
        InnerParams<7> p = inner_params(inner_kw);
        VecN<7> a0(7), tm(7);
        load(a0, a_hat, 7, "a_hat");
        load(tm, tau_max, 7, "tau_max");
        InnerLoop<7> inner(p, a0);
        Mat12 ad;
        Mat12x6 bd;
        Mat6x12 a_low;
        Mat6 m_inv;
        load_mat(ad, nb::cast<A2>(adm_kw["ad"]), "ad");
        load_mat(bd, nb::cast<A2>(adm_kw["bd"]), "bd");
        load_mat(a_low, nb::cast<A2>(adm_kw["a_low"]), "a_low");
        load_mat(m_inv, nb::cast<A2>(adm_kw["m_inv"]), "m_inv");
        Admittance adm(ad, bd, a_low, m_inv);
        Vec12 state;
        Vec8 x_c;
        load(state, nb::cast<A1>(adm_kw["state"]), 12, "state");
        load(x_c, nb::cast<A1>(adm_kw["x_c"]), 8, "x_c");
        adm.reset(state, x_c, nb::cast<double>(adm_kw["sign"]));
        load(inner.integral(), integral, 8, "integral");
        if (nb::isinstance<PyIdealPlant>(plant)) {
          PyIdealPlant& ip = nb::cast<PyIdealPlant&>(plant);
          IdealSensor<7> s(7);
          return run(ip.plant, s, guard, est, rm, adm, inner, tm, counts, mon, b, q0, w0, progress, chunk);
        }
        MujocoPlant& mp = nb::cast<PyPlant&>(plant).plant;
        SensorModel<Dyn>& s = nb::cast<SensorModel<Dyn>&>(sensor);
        return run(mp, s, guard, est, rm, adm, inner, tm, counts, mon, b, q0, w0, progress, chunk);
      },
      nb::arg("plant"), nb::arg("sensor").none(), nb::arg("guard"), nb::arg("estimator"), nb::arg("model"),
      nb::arg("admittance"), nb::arg("inner"), nb::arg("integral"), nb::arg("a_hat"), nb::arg("tau_max"),
      nb::arg("saturation_counts"), nb::arg("monitor"), nb::arg("rows"), nb::arg("push_log").none(),
      nb::arg("normals"), nb::arg("x_d").none(), nb::arg("x_d_dot").none(), nb::arg("x_d_ddot").none(),
      nb::arg("x_d_const"), nb::arg("q0"), nb::arg("w0"), nb::arg("progress").none(), nb::arg("chunk"),
      "The whole trial in C++ (trial.hpp), the GIL released between progress calls every `chunk` steps "
      "(Ctrl-C raises KeyboardInterrupt there). Returns a dict of the outcome (dqadmittance.sim.trial._CoreLoop).");
}

}  // namespace dqa::py
