// Bindings of the trial family: the MuJoCo plant (plant.hpp) on the mjModel / mjData of a Python
// mujoco.MjModel / MjData (their raw pointers, `_address`), and the whole trial loop (trial.hpp).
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

#include "dqadmittance/plant.hpp"
#include "expose.hpp"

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
}

}  // namespace dqa::py
