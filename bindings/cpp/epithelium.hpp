// epithelium.hpp: header-only C++17 wrapper over the C ABI of include/epithelium.h.
//
// epi::Tissue owns an epi_tissue handle (RAII, move-only); every failed call throws epi::Error carrying
// the status code and the library's message; queries return std::vector.
//
//   epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1);
//   std::vector<double> xyz = t.positions();   // 3 * t.size() doubles, node-major
//
// epi::Field is the host-owned mode: a framework that owns its nodes passes them each step and gets the
// model forces back (cpp_tests/test_chaste_driver.cpp shows it inside a Chaste-style force class).
//
//   epi::Field f(box_x, box_y);
//   f.compute(n, xyz, kinds, ids, forces);     // host's arrays, host's stable ids, any order
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "epithelium.h"

namespace epi {

/// A failed call: the status code and the message of epi_last_error().
class Error : public std::runtime_error {
 public:
  Error(epi_status status, const std::string& message) : std::runtime_error(message), status_(status) {}
  epi_status status() const noexcept { return status_; }

 private:
  epi_status status_;
};

/// Throws epi::Error for any status other than EPI_OK.
inline void check(epi_status s) {
  if (s != EPI_OK) throw Error(s, std::string(epi_status_name(s)) + ": " + epi_last_error());
}

/// Model parameters, initialised to the paper's values.
class Params {
 public:
  Params() { epi_params_default(&p_); }
  Params& set(const std::string& name, double value) {
    check(epi_params_set(&p_, name.c_str(), value));
    return *this;
  }
  double get(const std::string& name) const {
    double v = 0.0;
    check(epi_params_get(&p_, name.c_str(), &v));
    return v;
  }
  /// Every parameter name.
  static std::vector<std::string> names() {
    std::vector<std::string> out;
    for (size_t i = 0; i < epi_params_count(); ++i) out.emplace_back(epi_params_name(i));
    return out;
  }
  const epi_params* raw() const noexcept { return &p_; }
  epi_params* raw() noexcept { return &p_; }

 private:
  epi_params p_;
};

/// A user force: receives the node count, positions (3n), kinds (n) and time, and writes 3n doubles into
/// fxyz (zeroed). Throwing aborts the step (EPI_ERR_CALLBACK) and the tissue stays as before the step.
using Force = std::function<void(size_t n, const double* xyz, const int32_t* kinds, double t, double* fxyz)>;

/// A tissue owning its handle.
class Tissue {
 public:
  /// The [nx, ny, nz, ng] lattice, perturbed by U(-a, a) per axis.
  static Tissue lattice(uint32_t nx, uint32_t ny, uint32_t nz, uint32_t ng,
                        std::array<double, 3> perturb = {0.0, 0.0, 0.0}, const Params& params = Params(),
                        uint64_t seed = 1) {
    epi_tissue* t = nullptr;
    check(epi_tissue_new_lattice(nx, ny, nz, ng, perturb.data(), params.raw(), seed, &t));
    return Tissue(t);
  }

  /// Arbitrary nodes in the periodic box [0, box_x) x [0, box_y).
  static Tissue from_nodes(const std::vector<double>& xyz, const std::vector<int32_t>& kinds, double box_x,
                           double box_y, const Params& params = Params(), uint64_t seed = 1) {
    if (xyz.size() != 3 * kinds.size())
      throw Error(EPI_ERR_INVALID_ARGUMENT, "epi::Tissue::from_nodes: xyz has " + std::to_string(xyz.size()) +
                                                " doubles for " + std::to_string(kinds.size()) + " kinds");
    epi_tissue* t = nullptr;
    check(epi_tissue_new(kinds.size(), xyz.data(), kinds.data(), box_x, box_y, params.raw(), seed, &t));
    return Tissue(t);
  }

  Tissue(const Tissue&) = delete;
  Tissue& operator=(const Tissue&) = delete;
  Tissue(Tissue&& o) noexcept : t_(std::exchange(o.t_, nullptr)), forces_(std::move(o.forces_)) {}
  Tissue& operator=(Tissue&& o) noexcept {
    if (this != &o) {
      epi_tissue_free(t_);
      t_ = std::exchange(o.t_, nullptr);
      forces_ = std::move(o.forces_);
    }
    return *this;
  }
  ~Tissue() { epi_tissue_free(t_); }

  /// Number of nodes, ghosts included.
  size_t size() const noexcept { return epi_tissue_len(t_); }
  double time() const {
    double v = 0.0;
    check(epi_tissue_time(t_, &v));
    return v;
  }
  std::array<double, 2> box() const {
    std::array<double, 2> b{};
    check(epi_tissue_box(t_, &b[0], &b[1]));
    return b;
  }
  std::vector<double> positions() const {
    std::vector<double> v(3 * size());
    check(epi_tissue_positions(t_, v.data(), v.size()));
    return v;
  }
  std::vector<int32_t> kinds() const {
    std::vector<int32_t> v(size());
    check(epi_tissue_kinds(t_, v.data(), v.size()));
    return v;
  }
  std::vector<uint64_t> ids() const {
    std::vector<uint64_t> v(size());
    check(epi_tissue_ids(t_, v.data(), v.size()));
    return v;
  }
  /// Moves nodes without wrapping or re-triangulating (exactly 3 * size() doubles).
  void set_positions(const std::vector<double>& xyz) { check(epi_tissue_set_positions(t_, xyz.data(), xyz.size())); }

  /// Rebuilds the connectivity from the current positions.
  void remesh() { check(epi_tissue_remesh(t_)); }

  /// Edges as node-index pairs (2 per edge), and the periodic shift of each edge's second node.
  std::vector<uint32_t> edges() const { return sized<uint32_t>(epi_tissue_edges); }
  std::vector<int32_t> edge_shifts() const { return sized<int32_t>(epi_tissue_edge_shifts); }
  /// Triangles of the epithelial surface S^E (3 node indices each).
  std::vector<uint32_t> surface() const { return sized<uint32_t>(epi_tissue_surface); }

  /// Model forces: -grad(U_s + U_b) on cells, ghost springs on ghosts (3 * size() doubles).
  std::vector<double> forces() const {
    std::vector<double> f(3 * size());
    check(epi_tissue_forces(t_, f.data(), f.size()));
    return f;
  }
  /// {U_s, U_b}.
  std::array<double, 2> energy() const {
    std::array<double, 2> e{};
    check(epi_tissue_energy(t_, &e[0], &e[1]));
    return e;
  }
  /// G_j and A_j per node.
  std::pair<std::vector<double>, std::vector<double>> curvature() const {
    std::vector<double> g(size()), a(size());
    check(epi_tissue_curvature(t_, g.data(), a.data(), size()));
    return {g, a};
  }

  /// Advances nsteps steps (events included).
  void step(uint64_t nsteps) { check(epi_tissue_step(t_, nsteps)); }

  /// Adds a user force; returns its id. The callable is owned by this object.
  uint32_t add_force(Force f) {
    auto holder = std::make_unique<Force>(std::move(f));
    uint32_t id = 0;
    check(epi_tissue_add_force(t_, &Tissue::trampoline, holder.get(), &id));
    forces_.push_back(std::move(holder));
    return id;
  }
  void remove_force(uint32_t id) { check(epi_tissue_remove_force(t_, id)); }

  /// Scene switches by name ("proliferation", "renewal", "anoikis", "density_death", "z_anchor", "pin").
  void set_option(const std::string& name, double value) { check(epi_tissue_set_option(t_, name.c_str(), value)); }
  double get_option(const std::string& name) const {
    double v = 0.0;
    check(epi_tissue_get_option(t_, name.c_str(), &v));
    return v;
  }
  std::vector<int32_t> states() const {
    std::vector<int32_t> v(size());
    check(epi_tissue_states(t_, v.data(), v.size()));
    return v;
  }
  epi_events events() const {
    epi_events e{};
    check(epi_tissue_events(t_, &e));
    return e;
  }

  /// The raw handle, still owned by this object.
  epi_tissue* get() const noexcept { return t_; }

 private:
  explicit Tissue(epi_tissue* t) : t_(t) {}
  static int32_t trampoline(void* user, size_t n, const double* xyz, const int32_t* kinds, double t, double* f) {
    try {
      (*static_cast<Force*>(user))(n, xyz, kinds, t, f);
      return 0;
    } catch (...) {
      return 1;
    }
  }
  template <class T, class F>
  std::vector<T> sized(F f) const {
    size_t n = 0;
    check(f(t_, nullptr, 0, &n));
    std::vector<T> v(n);
    if (n > 0) check(f(t_, v.data(), v.size(), &n));
    return v;
  }
  epi_tissue* t_ = nullptr;
  std::vector<std::unique_ptr<Force>> forces_;  // kept alive as long as the handle that calls them
};

/// The host-owned mode: an epi_field handle (RAII, move-only). The host owns the nodes, their ids and the
/// time stepping; each compute() passes the current nodes and returns the model forces in the host's
/// order. Connectivity is carried between calls by id: new ids are inserted, missing ids removed.
class Field {
 public:
  /// A field with these parameters in the periodic box [0, box_x) x [0, box_y), no nodes yet.
  Field(double box_x, double box_y, const Params& params = Params()) {
    check(epi_field_new(params.raw(), box_x, box_y, &f_));
  }
  Field(const Field&) = delete;
  Field& operator=(const Field&) = delete;
  Field(Field&& o) noexcept : f_(std::exchange(o.f_, nullptr)) {}
  Field& operator=(Field&& o) noexcept {
    if (this != &o) {
      epi_field_free(f_);
      f_ = std::exchange(o.f_, nullptr);
    }
    return *this;
  }
  ~Field() { epi_field_free(f_); }

  /// The forces on n nodes into fxyz (3n doubles), without allocating: the per-step call of a driver.
  void compute(size_t n, const double* xyz, const int32_t* kinds, const uint64_t* ids, double* fxyz) {
    check(epi_field_compute(f_, n, xyz, kinds, ids, fxyz, 3 * n));
  }
  /// The same with vectors (xyz: 3n doubles, kinds and ids: n values); returns 3n doubles.
  std::vector<double> compute(const std::vector<double>& xyz, const std::vector<int32_t>& kinds,
                              const std::vector<uint64_t>& ids) {
    if (xyz.size() != 3 * ids.size() || kinds.size() != ids.size())
      throw Error(EPI_ERR_INVALID_ARGUMENT, "epi::Field::compute: " + std::to_string(xyz.size()) + " doubles and " +
                                                std::to_string(kinds.size()) + " kinds for " +
                                                std::to_string(ids.size()) + " ids");
    std::vector<double> f(xyz.size());
    compute(ids.size(), xyz.data(), kinds.data(), ids.data(), f.data());
    return f;
  }

  /// Nodes of the last successful compute (0 before the first).
  size_t size() const noexcept { return epi_field_len(f_); }
  /// What the last compute did (inserted, removed, rebuilt, flips, ...).
  epi_field_report last_call() const {
    epi_field_report r{};
    check(epi_field_last_call(f_, &r));
    return r;
  }
  /// {U_s, U_b} of the last compute.
  std::array<double, 2> energy() const {
    std::array<double, 2> e{};
    check(epi_field_energy(f_, &e[0], &e[1]));
    return e;
  }
  /// G_j and A_j of the last compute's nodes, in its order.
  std::pair<std::vector<double>, std::vector<double>> curvature() const {
    std::vector<double> g(size()), a(size());
    check(epi_field_curvature(f_, g.data(), a.data(), size()));
    return {g, a};
  }
  /// Edges (index pairs into the last compute's arrays), their periodic shifts, and the triangles of S^E.
  std::vector<uint32_t> edges() const { return sized<uint32_t>(epi_field_edges); }
  std::vector<int32_t> edge_shifts() const { return sized<int32_t>(epi_field_edge_shifts); }
  std::vector<uint32_t> surface() const { return sized<uint32_t>(epi_field_surface); }

  /// The raw handle, still owned by this object.
  epi_field* get() const noexcept { return f_; }

 private:
  template <class T, class F>
  std::vector<T> sized(F f) const {
    size_t n = 0;
    check(f(f_, nullptr, 0, &n));
    std::vector<T> v(n);
    if (n > 0) check(f(f_, v.data(), v.size(), &n));
    return v;
  }
  epi_field* f_ = nullptr;
};

}  // namespace epi
