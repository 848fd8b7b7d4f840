// Stepping through the C ABI: forward Euler with user forces, a failing callback rolls the step back,
// determinism, options, and turnover on a small tissue.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <cstring>
#include <string>
#include <vector>

#include "check.hpp"
#include "epithelium.hpp"

namespace {
std::string last() { return epi_last_error(); }
}  // namespace

TEST(user_force_moves_a_resting_lattice_by_dt_over_nu) {
  // The flat lattice feels no model force, so a uniform user force F moves every node by (dt/nu) F a step.
  epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1);
  std::vector<double> r0 = t.positions();
  size_t calls = 0;
  double last_time = -1.0;
  bool kinds_ok = true;
  t.add_force([&](size_t n, const double*, const int32_t* kinds, double time, double* f) {
    ++calls;
    last_time = time;
    for (size_t i = 0; i < n; ++i) {
      kinds_ok = kinds_ok && kinds[i] >= 0 && kinds[i] <= 2;
      f[3 * i] = 1.0;
      f[3 * i + 2] = -0.5;
    }
  });
  t.step(10);
  CHECK_EQ(calls, (size_t)10);
  CHECK_NEAR(last_time, 9 * 0.001, 1e-15);
  CHECK_NEAR(t.time(), 10 * 0.001, 1e-15);
  CHECK(kinds_ok);
  std::vector<double> r = t.positions();
  double worst = 0.0;
  for (size_t i = 0; i < r.size(); i += 3) {
    double dx = r[i] - r0[i];
    dx -= 8.0 * std::round(dx / 8.0);  // wrapped
    worst = std::max(worst, std::fabs(dx - 10 * 0.001 / 2.0 * 1.0));
    worst = std::max(worst, std::fabs(r[i + 2] - r0[i + 2] + 10 * 0.001 / 2.0 * 0.5));
    CHECK(r[i] >= 0.0 && r[i] < 8.0);
  }
  CHECK(worst < 1e-12);
}

TEST(failing_callback_aborts_the_step_and_leaves_the_tissue_as_before_it) {
  auto make = [] { return epi::Tissue::lattice(6, 6, 2, 1, {0.2, 0.2, 0.2}, epi::Params(), 3); };
  epi::Tissue ref = make();
  ref.add_force([](size_t n, const double*, const int32_t*, double, double* f) {
    for (size_t i = 0; i < 3 * n; ++i) f[i] = 0.1;
  });
  ref.step(2);
  epi::Tissue t = make();
  int calls = 0;
  t.add_force([&](size_t n, const double*, const int32_t*, double, double* f) {
    if (++calls == 3) throw std::runtime_error("host failure");
    for (size_t i = 0; i < 3 * n; ++i) f[i] = 0.1;
  });
  CHECK_EQ(epi_tissue_step(t.get(), 5), EPI_ERR_CALLBACK);
  CHECK_CONTAINS(last(), "step 3 of 5");
  CHECK_CONTAINS(last(), "user force 1");
  CHECK_NEAR(t.time(), 0.002, 1e-15);
  CHECK(t.positions() == ref.positions());  // bit for bit: the failed third step left no trace
}

TEST(non_finite_user_force_is_refused) {
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1);
  std::vector<double> r0 = t.positions();
  t.add_force([](size_t, const double*, const int32_t*, double, double* f) { f[4] = NAN; });
  CHECK_EQ(epi_tissue_step(t.get(), 1), EPI_ERR_NUMERICAL);
  CHECK_CONTAINS(last(), "node 1");
  CHECK(t.positions() == r0);
  CHECK_EQ(t.time(), 0.0);
}

TEST(user_force_arguments_are_checked) {
  epi::Tissue t = epi::Tissue::lattice(4, 4, 2, 1);
  uint32_t id = 0;
  CHECK_EQ(epi_tissue_add_force(t.get(), nullptr, nullptr, &id), EPI_ERR_NULL);
  CHECK_CONTAINS(last(), "`f`");
  CHECK_EQ(epi_tissue_remove_force(t.get(), 77), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`id` = 77");
  uint32_t a = t.add_force([](size_t, const double*, const int32_t*, double, double*) {});
  uint32_t b = t.add_force([](size_t, const double*, const int32_t*, double, double*) {});
  CHECK(a != b);
  t.remove_force(a);
  CHECK_EQ(epi_tissue_remove_force(t.get(), a), EPI_ERR_INVALID_ARGUMENT);
  CHECK_EQ(epi_tissue_step(nullptr, 1), EPI_ERR_NULL);
}

TEST(same_seed_same_run_bit_for_bit) {
  auto run = [](uint64_t seed) {
    epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.25, 0.25, 0.25}, epi::Params(), seed);
    t.set_option("proliferation", 1);
    t.set_option("renewal", 1);
    t.step(200);
    return t.positions();
  };
  CHECK(run(9) == run(9));
  CHECK(run(9) != run(10));
}

TEST(options_by_name) {
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1);
  for (const char* name : {"proliferation", "renewal", "anoikis", "density_death", "z_anchor", "pin"})
    CHECK_EQ(t.get_option(name), 0.0);
  t.set_option("proliferation", 2);
  CHECK_EQ(t.get_option("proliferation"), 2.0);
  t.set_option("pin", 1);
  CHECK_EQ(t.get_option("pin"), 1.0);
  CHECK_NEAR(t.get_option("pin_height"), 2 * 0.738431690356779, 1e-12);  // the epithelial layer, k = 2
  CHECK_EQ(epi_tissue_set_option(t.get(), "proliferation", 3), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`proliferation` = 3");
  CHECK_EQ(epi_tissue_set_option(t.get(), "renewal", 0.5), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`renewal` = 0.5");
  CHECK_EQ(epi_tissue_set_option(t.get(), "bogus", 1), EPI_ERR_INVALID_ARGUMENT);
  CHECK_CONTAINS(last(), "`bogus`");
  CHECK_EQ(epi_tissue_set_option(t.get(), "anoikis", NAN), EPI_ERR_INVALID_ARGUMENT);
  CHECK_EQ(t.get_option("proliferation"), 2.0);  // failed calls changed nothing
}

TEST(pinned_epithelium_keeps_its_height) {
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.2, 0.2, 0.2}, epi::Params(), 4);
  t.set_option("pin", 1);
  double z = t.get_option("pin_height");
  t.step(20);
  std::vector<double> r = t.positions();
  std::vector<int32_t> k = t.kinds();
  for (size_t i = 0; i < k.size(); ++i)
    if (k[i] == EPI_EPITHELIAL) CHECK_EQ(r[3 * i + 2], z);
}

TEST(renewing_rules_divide_and_mark_one_apoptosis_per_division) {
  // 1 h of the renewing rules on [8,10,2,1]: cells divide (ages start uniform in the cycle), each division
  // (no anoikis in this window) makes one other cell apoptotic, daughters get fresh unique ids.
  // (The epithelial count over 48 h is issue 5's renewing scene; see tests/scenes.rs.)
  epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1);
  t.set_option("proliferation", 1);
  t.set_option("renewal", 1);
  t.set_option("anoikis", 1);
  t.step(1000);
  epi_events e = t.events();
  std::vector<int32_t> k = t.kinds();
  std::vector<int32_t> st = t.states();
  int epithelial = 0, apoptotic = 0;
  for (size_t i = 0; i < k.size(); ++i) {
    epithelial += k[i] == EPI_EPITHELIAL;
    apoptotic += k[i] == EPI_EPITHELIAL && st[i] == EPI_APOPTOTIC;
  }
  std::printf("  1 h renewing: %llu divisions, %llu apoptosis onsets, %llu anoikis, %d epithelial (%d apoptotic)\n",
              (unsigned long long)e.divisions, (unsigned long long)e.apoptosis_onsets,
              (unsigned long long)e.anoikis_removals, epithelial, apoptotic);
  CHECK(e.divisions >= 3);
  CHECK_EQ(e.anoikis_removals, (uint64_t)0);
  CHECK_EQ(e.apoptosis_onsets, e.divisions);
  // Nobody finished apoptosis within 1 h of its onset, so the count grew by exactly one per division.
  CHECK_EQ((uint64_t)epithelial, 80 + e.divisions - e.apoptotic_removals);
  std::vector<uint64_t> ids = t.ids();
  std::vector<uint64_t> sorted = ids;
  std::sort(sorted.begin(), sorted.end());
  CHECK(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end());  // ids stay unique
  CHECK(*std::max_element(ids.begin(), ids.end()) >= 320);                   // daughters got new ids
}
