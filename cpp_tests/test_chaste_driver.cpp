// The host-owned mode in a Chaste-shaped driver: EpitheliumForce is a force class of the kind a Chaste user
// project adds to an OffLatticeSimulation; its AddForceContribution receives the host's nodes and adds this
// library's forces (springs, ghost springs, the exact bending force) to them. The host owns the nodes, the
// cells, the time loop (forward Euler) and the periodic wrap; the library owns the connectivity, carried
// from step to step by CellId. The tests, in the shape of a Chaste test suite, run the relaxation scene
// with the host's loop against the library's own epi_tissue_step, then divide and kill cells in the host.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "chaste_like.hpp"
#include "check.hpp"
#include "epithelium.hpp"

using namespace chaste_like;

/// This library's model forces as a Chaste force. Cells are identified by their CellId, ghost nodes (nodes
/// without a cell) by their node's global index tagged with the top bit. (Not the location index: it
/// changes whenever a cell dies, and the field would take the renumbered nodes for moved ones.) The
/// per-step buffers are kept, so a step allocates nothing.
class EpitheliumForce : public AbstractForce<3> {
 public:
  static constexpr uint64_t GHOST_ID = uint64_t(1) << 63;

  EpitheliumForce(double width, double depth, const epi::Params& params = epi::Params())
      : field_(width, depth, params) {}

  void AddForceContribution(NodeBasedCellPopulation& rCellPopulation) override {
    const unsigned n = rCellPopulation.GetNumNodes();
    xyz_.resize(3 * n);
    kinds_.resize(n);
    ids_.resize(n);
    forces_.resize(3 * n);
    for (unsigned i = 0; i < n; ++i) {
      const c_vector& r = rCellPopulation.GetNode(i)->rGetLocation();
      for (int d = 0; d < 3; ++d) xyz_[3 * i + d] = r[d];
      CellPtr cell = rCellPopulation.GetCellUsingLocationIndex(i);
      if (!cell) {
        kinds_[i] = EPI_GHOST;
        ids_[i] = GHOST_ID | rCellPopulation.GetNode(i)->GetIndex();
      } else {
        kinds_[i] = cell->GetCellType() == CellType::Epithelial ? EPI_EPITHELIAL : EPI_STROMAL;
        ids_[i] = cell->GetCellId();
      }
    }
    field_.compute(n, xyz_.data(), kinds_.data(), ids_.data(), forces_.data());
    for (unsigned i = 0; i < n; ++i)
      rCellPopulation.GetNode(i)->AddAppliedForceContribution({forces_[3 * i], forces_[3 * i + 1], forces_[3 * i + 2]});
  }

  const epi::Field& field() const { return field_; }
  const std::vector<uint64_t>& ids() const { return ids_; }

 private:
  epi::Field field_;
  std::vector<double> xyz_, forces_;
  std::vector<int32_t> kinds_;
  std::vector<uint64_t> ids_;
};

namespace {

/// The host's population from a library tissue: cell ids 1000 + i, ghost nodes without a cell.
NodeBasedCellPopulation population_from(const epi::Tissue& t, double damping) {
  std::array<double, 2> b = t.box();
  NodeBasedCellPopulation pop(b[0], b[1], damping);
  std::vector<double> xyz = t.positions();
  std::vector<int32_t> kinds = t.kinds();
  for (size_t i = 0; i < kinds.size(); ++i) {
    CellPtr cell;
    if (kinds[i] != EPI_GHOST)
      cell = std::make_shared<Cell>(1000 + i, kinds[i] == EPI_EPITHELIAL ? CellType::Epithelial : CellType::Stromal);
    pop.AddNode({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}, cell);
  }
  return pop;
}

/// max over nodes of |r_host - r_library|, matching node i of the tissue to its host node by id (the
/// population was made by population_from and no node was added or removed: node i has global index i).
double worst_difference(NodeBasedCellPopulation& pop, const epi::Tissue& t) {
  std::vector<double> xyz = t.positions();
  std::vector<int32_t> kinds = t.kinds();
  std::map<uint64_t, unsigned> host;
  for (unsigned i = 0; i < pop.GetNumNodes(); ++i) {
    CellPtr c = pop.GetCellUsingLocationIndex(i);
    host[c ? c->GetCellId() : EpitheliumForce::GHOST_ID | pop.GetNode(i)->GetIndex()] = i;
  }
  double worst = 0.0;
  for (size_t i = 0; i < kinds.size(); ++i) {
    uint64_t id = kinds[i] == EPI_GHOST ? (EpitheliumForce::GHOST_ID | i) : 1000 + i;
    auto it = host.find(id);
    if (it == host.end()) return std::numeric_limits<double>::infinity();
    const c_vector& r = pop.GetNode(it->second)->rGetLocation();
    for (int d = 0; d < 3; ++d) worst = std::max(worst, std::fabs(r[d] - xyz[3 * i + d]));
  }
  return worst;
}

}  // namespace

// class TestEpitheliumForce : public AbstractCellBasedTestSuite -- the two tests of a Chaste test suite.

TEST(chaste_driver_relaxation_matches_epi_tissue_step) {
  // The relaxation scene: [8,10,2,1], perturbation U(-1/4, 1/4) per axis, default parameters, no turnover.
  epi::Params params;
  const double dt = params.get("dt"), nu = params.get("nu");
  epi::Tissue library = epi::Tissue::lattice(8, 10, 2, 1, {0.25, 0.25, 0.25}, params, 2024);
  NodeBasedCellPopulation pop = population_from(library, nu);
  std::array<double, 2> b = library.box();
  auto force = std::make_shared<EpitheliumForce>(b[0], b[1], params);
  OffLatticeSimulation simulator(pop);
  simulator.AddForce(force);
  simulator.SetDt(dt);
  const unsigned steps = 500, chunk = 100;
  double worst = 0.0;
  uint64_t flips = 0, rebuilds = 0;
  for (unsigned done = 0; done < steps; done += chunk) {
    for (unsigned s = 0; s < chunk; ++s) {
      simulator.Solve(1);
      epi_field_report r = force->field().last_call();
      flips += r.flips;
      rebuilds += r.rebuilt;
    }
    library.step(chunk);
    worst = std::max(worst, worst_difference(pop, library));
  }
  std::printf("  chaste-style host loop vs epi_tissue_step, %u steps of [8,10,2,1]: max |r_host - r_lib| = %.3e "
              "(%llu flips, %llu builds in the host mode)\n",
              steps, worst, (unsigned long long)flips, (unsigned long long)rebuilds);
  CHECK(worst <= 1e-12);
  CHECK_EQ(rebuilds, (uint64_t)1);  // the first call only: every later step was a move
  CHECK(flips > 0);
  CHECK_EQ(force->field().last_call().calls, (uint64_t)steps);
  // The energies of the last call are those of the library's tissue one step earlier: check the current
  // ones instead, by computing once more at the current nodes.
  force->AddForceContribution(pop);
  std::array<double, 2> e_host = force->field().energy(), e_lib = library.energy();
  CHECK_NEAR(e_host[0], e_lib[0], 1e-12 * std::max(1.0, e_lib[0]));
  CHECK_NEAR(e_host[1], e_lib[1], 1e-12 * std::max(1.0, e_lib[1]));
  CHECK_EQ(force->field().surface().size(), library.surface().size());
  CHECK_EQ(force->field().edges().size(), library.edges().size());
}

TEST(chaste_driver_division_and_death_insert_and_remove_by_cell_id) {
  epi::Params params;
  const double nu = params.get("nu");
  epi::Tissue start = epi::Tissue::lattice(6, 6, 2, 1, {0.1, 0.1, 0.1}, params, 7);
  NodeBasedCellPopulation pop = population_from(start, nu);
  std::array<double, 2> b = start.box();
  auto force = std::make_shared<EpitheliumForce>(b[0], b[1], params);
  OffLatticeSimulation simulator(pop);
  simulator.AddForce(force);
  simulator.Solve(5);
  // An epithelial cell divides (it keeps its CellId and moves; the daughter is new), another dies.
  const unsigned none = ~0u;
  unsigned parent = none, victim = none;
  for (unsigned i = 0; i < pop.GetNumNodes(); ++i) {
    CellPtr c = pop.GetCellUsingLocationIndex(i);
    if (c && c->GetCellType() == CellType::Epithelial) {
      if (parent == none) parent = i;
      else if (victim == none && i > parent + 3) victim = i;
    }
  }
  CHECK(parent != none && victim != none);
  if (parent == none || victim == none) return;
  c_vector r = pop.GetNode(parent)->rGetLocation();
  pop.DivideCell(parent, {r[0] - 0.05, r[1], r[2]}, {r[0] + 0.05, r[1], r[2]},
                 std::make_shared<Cell>(5000, CellType::Epithelial));
  pop.RemoveNode(victim);
  for (unsigned i = 0; i < pop.GetNumNodes(); ++i) pop.GetNode(i)->ClearAppliedForce();
  force->AddForceContribution(pop);
  epi_field_report rep = force->field().last_call();
  CHECK_EQ(rep.inserted, (uint64_t)1);
  CHECK_EQ(rep.removed, (uint64_t)1);
  CHECK_EQ(rep.rebuilt, (uint64_t)0);  // followed incrementally: removal and insertion, no rebuild
  CHECK_EQ(rep.nodes, (uint64_t)pop.GetNumNodes());
  // The new node set gets the forces of a tissue built from scratch on the same nodes. (The host lists the
  // survivors in their old order and the daughter last, which is the field's own order: so bit for bit.)
  std::vector<double> xyz;
  std::vector<int32_t> kinds;
  for (unsigned i = 0; i < pop.GetNumNodes(); ++i) {
    const c_vector& p = pop.GetNode(i)->rGetLocation();
    xyz.insert(xyz.end(), p.begin(), p.end());
    CellPtr c = pop.GetCellUsingLocationIndex(i);
    kinds.push_back(!c ? EPI_GHOST : c->GetCellType() == CellType::Epithelial ? EPI_EPITHELIAL : EPI_STROMAL);
  }
  epi::Tissue fresh = epi::Tissue::from_nodes(xyz, kinds, b[0], b[1], params);
  std::vector<double> want = fresh.forces();
  double worst = 0.0;
  for (unsigned i = 0; i < pop.GetNumNodes(); ++i) {
    const c_vector& f = pop.GetNode(i)->rGetAppliedForce();
    for (int d = 0; d < 3; ++d) worst = std::max(worst, std::fabs(f[d] - want[3 * i + d]));
  }
  CHECK_EQ(worst, 0.0);
  // The host keeps stepping: pure moves again, maintained by flips.
  simulator.Solve(50);
  rep = force->field().last_call();
  CHECK_EQ(rep.inserted + rep.removed + rep.rebuilt, (uint64_t)0);
  CHECK_EQ(rep.calls, (uint64_t)(5 + 1 + 50));
}

TEST(field_refuses_bad_input_and_changes_nothing) {
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.1, 0.1, 0.1}, epi::Params(), 3);
  std::array<double, 2> b = t.box();
  std::vector<double> xyz = t.positions();
  std::vector<int32_t> kinds = t.kinds();
  std::vector<uint64_t> ids = t.ids();
  const size_t n = ids.size();
  epi::Field field(b[0], b[1]), twin(b[0], b[1]);
  // Queries before the first compute are refused, and len is 0.
  double us = 0.0;
  CHECK_EQ(epi_field_energy(field.get(), &us, nullptr), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(epi_last_error(), "no nodes yet");
  CHECK_EQ(field.size(), (size_t)0);
  std::vector<double> f0 = field.compute(xyz, kinds, ids);
  CHECK(twin.compute(xyz, kinds, ids) == f0);
  std::vector<double> out(3 * n, 7.0);
  auto refused = [&](epi_status want, const char* needle, const double* x, const int32_t* k, const uint64_t* id,
                     size_t len) {
    epi_status s = epi_field_compute(field.get(), n, x, k, id, out.data(), len);
    CHECK_EQ(s, want);
    CHECK_CONTAINS(epi_last_error(), needle);
    CHECK_CONTAINS(epi_last_error(), "epi_field_compute");
  };
  std::vector<uint64_t> dup = ids;
  dup[9] = ids[4];
  refused(EPI_ERR_INVALID_ARGUMENT, "`ids[9]` = 4 repeats `ids[4]`", xyz.data(), kinds.data(), dup.data(), 3 * n);
  std::vector<double> nan = xyz;
  nan[7] = std::nan("");
  refused(EPI_ERR_INVALID_ARGUMENT, "`xyz[7]` (node 2, y) = NaN", nan.data(), kinds.data(), ids.data(), 3 * n);
  std::vector<int32_t> bad_kind = kinds;
  bad_kind[3] = 7;
  refused(EPI_ERR_INVALID_ARGUMENT, "`kinds[3]` = 7 is not a node kind", xyz.data(), bad_kind.data(), ids.data(),
          3 * n);
  refused(EPI_ERR_NULL, "`ids`", xyz.data(), kinds.data(), nullptr, 3 * n);
  refused(EPI_ERR_BUFFER_TOO_SMALL, std::to_string(3 * n).c_str(), xyz.data(), kinds.data(), ids.data(), 3 * n - 1);
  refused(EPI_ERR_NULL, "`xyz`", nullptr, kinds.data(), ids.data(), 3 * n);
  refused(EPI_ERR_NULL, "`kinds`", xyz.data(), nullptr, ids.data(), 3 * n);
  CHECK_EQ(epi_field_compute(field.get(), n, xyz.data(), kinds.data(), ids.data(), nullptr, 3 * n), EPI_ERR_NULL);
  CHECK_CONTAINS(epi_last_error(), "`fxyz`");
  CHECK_EQ(epi_field_compute(nullptr, n, xyz.data(), kinds.data(), ids.data(), out.data(), 3 * n), EPI_ERR_NULL);
  CHECK_CONTAINS(epi_last_error(), "`f`");
  CHECK_EQ(epi_field_compute(field.get(), 0, xyz.data(), kinds.data(), ids.data(), out.data(), 0),
           EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(epi_last_error(), "`n` = 0");
  // Two nodes on one spot: accepted input, no connectivity (EPI_ERR_GEOMETRY), both as a move and as a new
  // node set.
  std::vector<double> same = xyz;
  for (int d = 0; d < 3; ++d) same[3 + d] = same[d];
  refused(EPI_ERR_GEOMETRY, "coincide", same.data(), kinds.data(), ids.data(), 3 * n);
  std::vector<uint64_t> other = ids;
  other[5] = 99999;
  refused(EPI_ERR_GEOMETRY, "coincide", same.data(), kinds.data(), other.data(), 3 * n);
  CHECK(std::all_of(out.begin(), out.end(), [](double v) { return v == 7.0; }));  // never written
  // The field is as its twin that saw none of this.
  CHECK_EQ(field.last_call().calls, (uint64_t)1);
  CHECK(field.energy() == twin.energy());
  CHECK(field.edges() == twin.edges());
  for (size_t i = 0; i < xyz.size(); ++i) xyz[i] += 1e-3 * f0[i];
  CHECK(field.compute(xyz, kinds, ids) == twin.compute(xyz, kinds, ids));
  CHECK(field.surface() == twin.surface());
  CHECK(field.curvature() == twin.curvature());
  CHECK(field.edge_shifts() == twin.edge_shifts());
  // Queries: short buffers are refused with the needed length, len = 0 asks for it.
  std::vector<double> g(n - 1), a(n - 1);
  CHECK_EQ(epi_field_curvature(field.get(), g.data(), a.data(), n - 1), EPI_ERR_BUFFER_TOO_SMALL);
  CHECK_CONTAINS(epi_last_error(), std::to_string(n) + " elements needed");
  size_t needed = 0;
  CHECK_EQ(epi_field_edges(field.get(), nullptr, 0, &needed), EPI_OK);
  CHECK_EQ(needed, field.edges().size());
  CHECK(needed > 0 && needed % 2 == 0);
  std::vector<uint32_t> few(2);
  CHECK_EQ(epi_field_surface(field.get(), few.data(), few.size(), &needed), EPI_ERR_BUFFER_TOO_SMALL);
  CHECK_EQ(needed, field.surface().size());
  CHECK_EQ(epi_field_len(nullptr), (size_t)0);
  epi_field_report rep{};
  CHECK_EQ(epi_field_last_call(nullptr, &rep), EPI_ERR_NULL);
  epi_field* none = nullptr;
  CHECK_EQ(epi_field_new(nullptr, -1.0, 2.0, &none), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(epi_last_error(), "`box_x` = -1");
  CHECK(none == nullptr);
  epi_field_free(nullptr);  // a no-op
  // The wrapper refuses mismatched vectors before calling the library.
  bool threw = false;
  try {
    field.compute(xyz, kinds, std::vector<uint64_t>(ids.begin(), ids.end() - 1));
  } catch (const epi::Error& e) {
    threw = e.status() == EPI_ERR_INVALID_ARGUMENT;
  }
  CHECK(threw);
}
