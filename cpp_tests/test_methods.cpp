// The time-stepping methods through the C ABI (issue 6): epi_tissue_set_method / epi_tissue_get_method,
// bad names and tolerances refused without change, a dt too large refused and undone, and the max
// displacement option.
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "check.hpp"
#include "epithelium.hpp"

namespace {
std::string last_error() { return epi_last_error(); }
}  // namespace

TEST(methods_by_name) {
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.2, 0.2, 0.2}, epi::Params(), 3);
  const char* name = nullptr;
  double tol = -1;
  CHECK_EQ(epi_tissue_get_method(t.get(), &name, &tol), EPI_OK);
  CHECK(std::strcmp(name, "euler") == 0);
  CHECK_EQ(tol, 0.0);
  CHECK_EQ(epi_tissue_set_method(t.get(), "bs32", 1e-5), EPI_OK);
  CHECK_EQ(epi_tissue_get_method(t.get(), &name, &tol), EPI_OK);
  CHECK(std::strcmp(name, "bs32") == 0);
  CHECK_EQ(tol, 1e-5);
  CHECK_EQ(epi_tissue_get_method(t.get(), nullptr, nullptr), EPI_OK);
  // Refused, and nothing changes.
  CHECK_EQ(epi_tissue_set_method(t.get(), "rk5", 0), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last_error(), "epi_tissue_set_method");
  CHECK_CONTAINS(last_error(), "unknown method \"rk5\"");
  CHECK_EQ(epi_tissue_set_method(t.get(), "capped_euler", NAN), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last_error(), "`tolerance` = NaN");
  CHECK_EQ(epi_tissue_set_method(t.get(), "capped_euler", -1), EPI_ERR_INVALID_ARGUMENT);
  CHECK_EQ(epi_tissue_set_method(t.get(), "rk4", 1e-3), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last_error(), "must be 0");
  CHECK_EQ(epi_tissue_set_method(t.get(), nullptr, 0), EPI_ERR_NULL);
  CHECK_EQ(epi_tissue_set_method(nullptr, "rk4", 0), EPI_ERR_NULL);
  CHECK_EQ(epi_tissue_get_method(t.get(), &name, &tol), EPI_OK);
  CHECK(std::strcmp(name, "bs32") == 0);
  CHECK_EQ(tol, 1e-5);
}

TEST(rk4_steps_close_to_euler_and_differs) {
  auto run = [](const char* method) {
    epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.2, 0.2, 0.2}, epi::Params(), 5);
    CHECK_EQ(epi_tissue_set_method(t.get(), method, 0), EPI_OK);
    t.step(50);
    CHECK_NEAR(t.time(), 0.05, 1e-15);
    return t.positions();
  };
  std::vector<double> e = run("euler"), r = run("rk4");
  double worst = 0;
  for (size_t i = 0; i < e.size(); ++i) worst = std::fmax(worst, std::fabs(e[i] - r[i]));
  CHECK(worst > 0 && worst < 0.05);
  CHECK(run("rk4") == r);  // deterministic
}

TEST(dt_too_large_is_refused_and_undone) {
  epi::Params p;
  p.set("dt", 2.0);
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.25, 0.25, 0.25}, p, 1);
  CHECK_EQ(t.get_option("max_displacement"), 1.5);  // the spring cutoff
  CHECK_EQ(epi_tissue_set_method(t.get(), "heun", 0), EPI_OK);
  std::vector<double> r0 = t.positions();
  CHECK_EQ(epi_tissue_step(t.get(), 1), EPI_ERR_NUMERICAL);
  CHECK_CONTAINS(last_error(), "more than the bound 1.5 CD");
  CHECK(t.positions() == r0);
  CHECK_EQ(t.time(), 0.0);
  CHECK_EQ(epi_tissue_set_option(t.get(), "max_displacement", -1), EPI_ERR_INVALID_ARGUMENT);
  CHECK_EQ(epi_tissue_set_option(t.get(), "max_displacement", 1e3), EPI_OK);
  CHECK_EQ(t.get_option("max_displacement"), 1e3);
  CHECK_EQ(epi_tissue_set_option(t.get(), "max_displacement", 0), EPI_OK);
  CHECK_EQ(t.get_option("max_displacement"), 1.5);
}
