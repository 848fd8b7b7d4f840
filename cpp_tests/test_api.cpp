// C ABI: creation, queries, parameters and every error path, through the raw C calls and the RAII wrapper.
#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "check.hpp"
#include "epithelium.hpp"

namespace {

std::string last() { return epi_last_error(); }

const double kRow = std::sqrt(3.0) / 2.0;

}  // namespace

TEST(abi_version_matches_header) {
  CHECK_EQ(epi_abi_version(), (uint32_t)EPI_ABI_VERSION);
  CHECK(std::strlen(epi_version()) > 0);
  CHECK_EQ(std::string(epi_status_name(EPI_ERR_BUFFER_TOO_SMALL)), std::string("EPI_ERR_BUFFER_TOO_SMALL"));
}

TEST(paper_lattice_counts_and_box) {
  epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1);
  CHECK_EQ(t.size(), (size_t)320);
  std::vector<int32_t> k = t.kinds();
  int count[3] = {0, 0, 0};
  for (int32_t v : k) {
    CHECK(v >= 0 && v <= 2);
    if (v >= 0 && v <= 2) ++count[v];
  }
  CHECK_EQ(count[EPI_GHOST], 160);
  CHECK_EQ(count[EPI_STROMAL], 80);
  CHECK_EQ(count[EPI_EPITHELIAL], 80);
  auto b = t.box();
  CHECK_EQ(b[0], 8.0);
  CHECK_NEAR(b[1], 10 * kRow, 1e-14);
  CHECK_EQ(t.time(), 0.0);
  std::vector<uint64_t> ids = t.ids();
  for (size_t i = 0; i < ids.size(); ++i) CHECK_EQ(ids[i], (uint64_t)i);
}

TEST(lattice_positions_follow_model_formula) {
  // Node (i, j, k): x = i + ((j%2) + (k%2))/2 wrapped, y = j sqrt3/2, z = k dz; order k, j, i.
  const double dz = 0.738431690356779;
  epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1);
  std::vector<double> xyz = t.positions();
  Eigen::Map<const Eigen::Matrix<double, 3, Eigen::Dynamic>> P(xyz.data(), 3, (Eigen::Index)t.size());
  size_t n = 0;
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 10; ++j)
      for (int i = 0; i < 8; ++i, ++n) {
        double x = std::fmod(i + 0.5 * ((j % 2) + (k % 2)), 8.0);
        CHECK_NEAR(P(0, n), x, 1e-14);
        CHECK_NEAR(P(1, n), j * kRow, 1e-14);
        CHECK_NEAR(P(2, n), k * dz, 1e-14);
      }
  // Each layer's centroid: z = k dz; the whole sheet is inside the box.
  CHECK((P.row(0).array() >= 0.0).all() && (P.row(0).array() < 8.0).all());
  CHECK((P.row(1).array() >= 0.0).all() && (P.row(1).array() < 10 * kRow).all());
}

TEST(perturbed_lattice_is_seeded_and_bounded) {
  epi::Tissue a = epi::Tissue::lattice(8, 10, 2, 1, {0.25, 0.25, 0.25}, epi::Params(), 5);
  epi::Tissue b = epi::Tissue::lattice(8, 10, 2, 1, {0.25, 0.25, 0.25}, epi::Params(), 5);
  epi::Tissue c = epi::Tissue::lattice(8, 10, 2, 1, {0.25, 0.25, 0.25}, epi::Params(), 6);
  epi::Tissue exact = epi::Tissue::lattice(8, 10, 2, 1);
  CHECK(a.positions() == b.positions());
  CHECK(a.positions() != c.positions());
  std::vector<double> pa = a.positions(), pe = exact.positions();
  double box[3] = {8.0, 10 * kRow, 0.0};
  double worst = 0.0;
  for (size_t i = 0; i < pa.size(); ++i) {
    double d = pa[i] - pe[i];
    int axis = (int)(i % 3);
    if (axis < 2) d -= box[axis] * std::round(d / box[axis]);
    worst = std::max(worst, std::fabs(d));
  }
  CHECK(worst <= 0.25);
  CHECK(worst > 0.2);  // 960 draws from U(-1/4, 1/4): the largest is this close to the bound
}

TEST(arbitrary_nodes_roundtrip) {
  // The nodes of a small lattice, given as arrays: the same positions and kinds come back.
  epi::Tissue lat = epi::Tissue::lattice(4, 4, 2, 1, {0.1, 0.1, 0.1});
  std::vector<double> xyz = lat.positions();
  std::vector<int32_t> kinds = lat.kinds();
  auto b = lat.box();
  epi::Tissue t = epi::Tissue::from_nodes(xyz, kinds, b[0], b[1]);
  CHECK(t.positions() == xyz);
  CHECK(t.kinds() == kinds);
  // set_positions: no wrapping, exact values back.
  std::vector<double> moved = xyz;
  moved[0] = -0.5;
  moved[4] = b[1] + 0.25;
  t.set_positions(moved);
  CHECK(t.positions() == moved);
}

TEST(too_few_or_coincident_nodes_are_geometry_errors) {
  epi_tissue* t = nullptr;
  std::vector<double> xyz = {0.5, 0.5, 0.0, 1.5, 0.25, 1.0, 0.1, 1.9, -2.0};
  std::vector<int32_t> kinds = {EPI_EPITHELIAL, EPI_STROMAL, EPI_GHOST};
  CHECK_EQ(epi_tissue_new(3, xyz.data(), kinds.data(), 2.0, 2.0, nullptr, 1, &t), EPI_ERR_GEOMETRY);
  CHECK_CONTAINS(last(), "at least 4 points");
  epi::Tissue lat = epi::Tissue::lattice(4, 4, 2, 1);
  std::vector<double> r = lat.positions();
  std::vector<int32_t> k = lat.kinds();
  for (int d = 0; d < 3; ++d) r[3 * 7 + d] = r[3 * 3 + d];  // node 7 onto node 3
  CHECK_EQ(epi_tissue_new(k.size(), r.data(), k.data(), lat.box()[0], lat.box()[1], nullptr, 1, &t), EPI_ERR_GEOMETRY);
  CHECK_CONTAINS(last(), "coincide");
  CHECK(t == nullptr);
}

TEST(lattice_errors_name_the_argument) {
  epi_tissue* t = nullptr;
  const double ok[3] = {0.0, 0.0, 0.0};
  struct Case {
    uint32_t nx, ny, nz, ng;
    const char* needle;
  } cases[] = {{8, 9, 2, 1, "`ny` = 9"}, {0, 10, 2, 1, "`nx` = 0"}, {8, 0, 2, 1, "`ny` = 0"}, {8, 10, 1, 1, "`nz` = 1"},
               {8, 10, 0, 1, "`nz` = 0"}};
  for (const Case& c : cases) {
    CHECK_EQ(epi_tissue_new_lattice(c.nx, c.ny, c.nz, c.ng, ok, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
    CHECK_CONTAINS(last(), c.needle);
    CHECK(t == nullptr);
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double bad[][3] = {{-0.1, 0.0, 0.0}, {0.0, nan, 0.0}, {0.0, 0.0, INFINITY}};
  const char* needles[] = {"`perturb[0]` = -0.1", "`perturb[1]` = NaN", "`perturb[2]` = inf"};
  for (int i = 0; i < 3; ++i) {
    CHECK_EQ(epi_tissue_new_lattice(8, 10, 2, 1, bad[i], nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
    CHECK_CONTAINS(last(), needles[i]);
  }
  CHECK_EQ(epi_tissue_new_lattice(8, 10, 2, 1, ok, nullptr, 1, nullptr), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`out`");
  CHECK(t == nullptr);
}

TEST(new_errors_name_the_argument) {
  epi_tissue* t = nullptr;
  std::vector<double> xyz = {0.5, 0.5, 0.0, 1.5, 0.5, 0.0};
  std::vector<int32_t> kinds = {EPI_EPITHELIAL, EPI_STROMAL};
  CHECK_EQ(epi_tissue_new(2, nullptr, kinds.data(), 2.0, 2.0, nullptr, 1, &t), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`xyz`");
  CHECK_EQ(epi_tissue_new(2, xyz.data(), nullptr, 2.0, 2.0, nullptr, 1, &t), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`kinds`");
  CHECK_EQ(epi_tissue_new(0, xyz.data(), kinds.data(), 2.0, 2.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`n` = 0");
  CHECK_EQ(epi_tissue_new(2, xyz.data(), kinds.data(), 0.0, 2.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`box_x` = 0");
  CHECK_EQ(epi_tissue_new(2, xyz.data(), kinds.data(), 2.0, -1.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`box_y` = -1");
  CHECK_EQ(epi_tissue_new(2, xyz.data(), kinds.data(), NAN, 2.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`box_x` = NaN");
  std::vector<int32_t> bad_kinds = {EPI_EPITHELIAL, 7};
  CHECK_EQ(epi_tissue_new(2, xyz.data(), bad_kinds.data(), 2.0, 2.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`kinds[1]` = 7");
  std::vector<double> outside = {0.5, 0.5, 0.0, 2.5, 0.5, 0.0};
  CHECK_EQ(epi_tissue_new(2, outside.data(), kinds.data(), 2.0, 2.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "node 1");
  CHECK_CONTAINS(last(), "outside");
  std::vector<double> nonfinite = {0.5, 0.5, 0.0, 1.5, 0.5, NAN};
  CHECK_EQ(epi_tissue_new(2, nonfinite.data(), kinds.data(), 2.0, 2.0, nullptr, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`xyz[5]`");
  CHECK(t == nullptr);
  // The wrapper throws with status and message.
  bool thrown = false;
  try {
    epi::Tissue::from_nodes(outside, kinds, 2.0, 2.0);
  } catch (const epi::Error& e) {
    thrown = true;
    CHECK_EQ(e.status(), EPI_ERR_INVALID_ARGUMENT);
    CHECK_CONTAINS(std::string(e.what()), "outside");
  }
  CHECK(thrown);
}

TEST(queries_check_null_and_short_buffers) {
  epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1);
  std::vector<double> xyz(3 * 320);
  std::vector<int32_t> kinds(320);
  std::vector<uint64_t> ids(320);
  CHECK_EQ(epi_tissue_positions(t.get(), xyz.data(), 959), EPI_ERR_BUFFER_TOO_SMALL);
  CHECK_CONTAINS(last(), "960");
  CHECK_CONTAINS(last(), "`xyz`");
  CHECK_EQ(epi_tissue_kinds(t.get(), kinds.data(), 319), EPI_ERR_BUFFER_TOO_SMALL);
  CHECK_CONTAINS(last(), "`kinds`");
  CHECK_EQ(epi_tissue_ids(t.get(), ids.data(), 0), EPI_ERR_BUFFER_TOO_SMALL);
  CHECK_CONTAINS(last(), "`ids`");
  CHECK_EQ(epi_tissue_positions(t.get(), nullptr, 960), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`xyz`");
  CHECK_EQ(epi_tissue_positions(nullptr, xyz.data(), 960), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`t`");
  CHECK_EQ(epi_tissue_kinds(nullptr, kinds.data(), 320), EPI_ERR_NULL);
  CHECK_EQ(epi_tissue_ids(nullptr, ids.data(), 320), EPI_ERR_NULL);
  double v = 0.0;
  CHECK_EQ(epi_tissue_time(nullptr, &v), EPI_ERR_NULL);
  CHECK_EQ(epi_tissue_time(t.get(), nullptr), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`out`");
  CHECK_EQ(epi_tissue_len(nullptr), (size_t)0);
  epi_tissue_free(nullptr);  // a no-op
  // Longer buffers are fine; the tail is untouched.
  std::vector<int32_t> longer(330, -9);
  CHECK_EQ(epi_tissue_kinds(t.get(), longer.data(), longer.size()), EPI_OK);
  CHECK_EQ(longer[325], -9);
}

TEST(set_positions_failure_changes_nothing) {
  epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1, {0.1, 0.1, 0.1});
  std::vector<double> before = t.positions();
  std::vector<double> bad = before;
  bad[100] = NAN;
  CHECK_EQ(epi_tissue_set_positions(t.get(), bad.data(), bad.size()), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`xyz[100]`");
  CHECK(t.positions() == before);
  CHECK_EQ(epi_tissue_set_positions(t.get(), before.data(), before.size() - 3), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`len` = 957");
  CHECK_EQ(epi_tissue_set_positions(t.get(), nullptr, before.size()), EPI_ERR_NULL);
  CHECK_EQ(epi_tissue_set_positions(nullptr, before.data(), before.size()), EPI_ERR_NULL);
  CHECK(t.positions() == before);
}

TEST(params_defaults_and_names) {
  epi_params p;
  epi_params_default(&p);
  CHECK_EQ(p.k, 20.0);
  CHECK_EQ(p.p_same, 1.0);
  CHECK_EQ(p.p_diff, 0.5);
  CHECK_EQ(p.nu, 2.0);
  CHECK_EQ(p.cutoff, 1.5);
  CHECK_EQ(p.k_ghost, 15.0);
  CHECK_EQ(p.alpha, 1.01);
  CHECK_EQ(p.beta, 4.0);
  CHECK_EQ(p.dt, 0.001);
  CHECK_EQ(p.division_separation, 0.1);
  CHECK_NEAR(p.critical_area, 0.98 * kRow, 1e-15);
  epi::Params wp;
  std::set<std::string> names;
  for (const std::string& n : epi::Params::names()) {
    names.insert(n);
    double v = wp.get(n);  // every listed name is readable
    CHECK(std::isfinite(v));
  }
  for (const char* n : {"k", "p_same", "p_diff", "nu", "cutoff", "k_ghost", "alpha", "beta", "dt", "division_separation"})
    CHECK(names.count(n) == 1);
  CHECK(epi_params_name(epi_params_count()) == nullptr);
  wp.set("beta", 0.0).set("alpha", 1.5);
  CHECK_EQ(wp.raw()->beta, 0.0);
  CHECK_EQ(wp.get("alpha"), 1.5);
}

TEST(params_errors_name_the_parameter) {
  epi_params p;
  epi_params_default(&p);
  epi_params before = p;
  struct Case {
    const char* name;
    double value;
    const char* needle;
  } cases[] = {{"nu", 0.0, "`nu` = 0"},        {"dt", 0.0, "`dt` = 0"},          {"dt", -1e-3, "`dt` = -0.001"},
               {"alpha", 0.0, "`alpha` = 0"},  {"alpha", 0.5, "`alpha` = 0.5 must be >= 1"},  {"k", -1.0, "`k` = -1"},          {"k_ghost", -2.0, "`k_ghost` = -2"},
               {"cutoff", 0.0, "`cutoff` = 0"}, {"beta", NAN, "`beta` = NaN"},   {"nu", INFINITY, "`nu` = inf"},
               {"no_such", 1.0, "`no_such`"}};
  for (const Case& c : cases) {
    CHECK_EQ(epi_params_set(&p, c.name, c.value), EPI_ERR_INVALID_ARGUMENT);
    CHECK_CONTAINS(last(), c.needle);
    CHECK(std::memcmp(&p, &before, sizeof p) == 0);
  }
  double v = 0.0;
  CHECK_EQ(epi_params_get(&p, "no_such", &v), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "no_such");
  CHECK_EQ(epi_params_set(nullptr, "k", 1.0), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`p`");
  CHECK_EQ(epi_params_set(&p, nullptr, 1.0), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`name`");
  CHECK_EQ(epi_params_get(&p, "k", nullptr), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`value`");
  // A struct edited by hand into an invalid state is refused at creation, naming the field.
  p.nu = -1.0;
  epi_tissue* t = nullptr;
  CHECK_EQ(epi_tissue_new_lattice(8, 10, 2, 1, nullptr, &p, 1, &t), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`nu` = -1");
  CHECK(t == nullptr);
  // The wrapper throws and keeps the old value.
  epi::Params wp;
  bool thrown = false;
  try {
    wp.set("dt", -1.0);
  } catch (const epi::Error& e) {
    thrown = true;
    CHECK_EQ(e.status(), EPI_ERR_INVALID_ARGUMENT);
  }
  CHECK(thrown);
  CHECK_EQ(wp.get("dt"), 0.001);
}

TEST(wrapper_is_move_only_raii) {
  static_assert(!std::is_copy_constructible<epi::Tissue>::value, "Tissue must not be copyable");
  static_assert(std::is_nothrow_move_constructible<epi::Tissue>::value, "Tissue must be movable");
  epi::Tissue a = epi::Tissue::lattice(4, 4, 2, 0);
  epi_tissue* raw = a.get();
  epi::Tissue b = std::move(a);
  CHECK(a.get() == nullptr);
  CHECK(b.get() == raw);
  CHECK_EQ(b.size(), (size_t)32);
  b = epi::Tissue::lattice(4, 4, 3, 1);
  CHECK_EQ(b.size(), (size_t)80);
}
