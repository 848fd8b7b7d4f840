// Threads (issue 9): eight tissues stepped on eight std::threads at once equal, bit for bit, the same
// tissues stepped one after another; epi_last_error is per thread. Raw C calls only.
#include <atomic>
#include <cstdint>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "check.hpp"
#include "epithelium.h"

namespace {

struct Result {
  epi_status status = EPI_OK;
  std::vector<uint64_t> bits;  // time, positions, ages and forces as bit patterns
  std::vector<uint64_t> ids;
  std::vector<int32_t> kinds, states;
  uint64_t divisions = 0, rebuilds = 0;
  std::string error;
};

uint64_t bits_of(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

// A C callback with a per-tissue user pointer: pulls epithelial nodes towards z = *user.
extern "C" int32_t pull(void* user, size_t n, const double* xyz, const int32_t* kinds, double, double* f) {
  const double z0 = *static_cast<const double*>(user);
  for (size_t i = 0; i < n; ++i)
    if (kinds[i] == EPI_EPITHELIAL) f[3 * i + 2] = 0.5 * (z0 - xyz[3 * i + 2]);
  return 0;
}

// Tissue k: its own seed, short cycles (divisions and removals within 30 steps), turnover and a user force.
Result run_one(int k) {
  Result r;
  epi_params p;
  epi_params_default(&p);
  // No bending: this tiny, fast-cycling tissue opens holes in S^E (README, Known problems) where the
  // bending force throws nodes further in one step than the step's displacement bound allows.
  epi_params_set(&p, "beta", 0.0);
  epi_params_set(&p, "cycle_min", 0.02);
  epi_params_set(&p, "cycle_max", 0.05);
  epi_params_set(&p, "min_death_age", 0.01);
  epi_params_set(&p, "apoptosis_duration", 0.02);
  const double perturb[3] = {0.1, 0.1, 0.05};
  epi_tissue* t = nullptr;
  r.status = epi_tissue_new_lattice(4, 4, 2, 1, perturb, &p, 200 + (uint64_t)k, &t);
  if (r.status != EPI_OK) {
    r.error = epi_last_error();
    return r;
  }
  epi_tissue_set_option(t, "proliferation", 1);
  epi_tissue_set_option(t, "renewal", 1);
  epi_tissue_set_option(t, "anoikis", 1);
  double z0 = 0.7 + 0.01 * k;
  uint32_t id = 0;
  epi_tissue_add_force(t, pull, &z0, &id);
  r.status = epi_tissue_step(t, 30);
  if (r.status != EPI_OK) r.error = epi_last_error();
  size_t n = epi_tissue_len(t);
  std::vector<double> xyz(3 * n), ages(n), f(3 * n);
  r.ids.resize(n);
  r.kinds.resize(n);
  r.states.resize(n);
  double time = 0;
  epi_tissue_time(t, &time);
  epi_tissue_positions(t, xyz.data(), xyz.size());
  epi_tissue_ages(t, ages.data(), n);
  epi_tissue_forces(t, f.data(), f.size());
  epi_tissue_ids(t, r.ids.data(), n);
  epi_tissue_kinds(t, r.kinds.data(), n);
  epi_tissue_states(t, r.states.data(), n);
  epi_events e;
  epi_tissue_events(t, &e);
  r.divisions = e.divisions;
  r.rebuilds = e.rebuilds;
  r.bits.push_back(bits_of(time));
  for (double v : xyz) r.bits.push_back(bits_of(v));
  for (double v : ages) r.bits.push_back(bits_of(v));
  for (double v : f) r.bits.push_back(bits_of(v));
  epi_tissue_free(t);
  return r;
}

}  // namespace

TEST(threads_eight_tissues_at_once_equal_sequential_bit_for_bit) {
  std::vector<Result> seq;
  for (int k = 0; k < 8; ++k) seq.push_back(run_one(k));
  uint64_t divisions = 0;
  for (const Result& r : seq) {
    CHECK_EQ(r.status, EPI_OK);
    divisions += r.divisions;
  }
  CHECK(divisions > 0);  // turnover happened: the runs draw from their random streams
  for (int k = 0; k < 8; ++k) CHECK_EQ(seq[k].status, EPI_OK);
  CHECK(seq[0].bits != seq[1].bits);
  std::vector<Result> par(8);
  std::atomic<int> ready{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < 8; ++k)
    threads.emplace_back([&, k] {
      ready.fetch_add(1);
      while (ready.load() < 8) std::this_thread::yield();  // start together
      par[k] = run_one(k);
    });
  for (auto& th : threads) th.join();
  for (int k = 0; k < 8; ++k) {
    CHECK_EQ(par[k].status, seq[k].status);
    CHECK(par[k].bits == seq[k].bits);
    CHECK(par[k].ids == seq[k].ids);
    CHECK(par[k].kinds == seq[k].kinds);
    CHECK(par[k].states == seq[k].states);
    CHECK_EQ(par[k].rebuilds, seq[k].rebuilds);
  }
}

TEST(threads_last_error_is_per_thread) {
  CHECK_EQ(epi_tissue_new_lattice(8, 9, 2, 1, nullptr, nullptr, 1, nullptr), EPI_ERR_NULL);
  std::string mine = epi_last_error();
  CHECK_CONTAINS(mine, "epi_tissue_new_lattice: argument `out` is NULL");
  std::vector<std::string> fresh(8), after(8);
  std::atomic<int> failed{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < 8; ++i)
    threads.emplace_back([&, i] {
      fresh[i] = epi_last_error();
      epi_params p;
      epi_params_default(&p);
      std::string name = "no_such_parameter_" + std::to_string(i);
      epi_params_set(&p, name.c_str(), 1.0);
      failed.fetch_add(1);
      while (failed.load() < 8) std::this_thread::yield();  // every thread has failed before any reads
      after[i] = epi_last_error();
    });
  for (auto& th : threads) th.join();
  for (int i = 0; i < 8; ++i) {
    CHECK_EQ(fresh[i], std::string(""));
    CHECK_CONTAINS(after[i], "epi_params_set: invalid argument");
    CHECK_CONTAINS(after[i], "unknown parameter name `no_such_parameter_" + std::to_string(i) + "`");
    for (int j = 0; j < 8; ++j)
      if (j != i) CHECK(after[i].find("no_such_parameter_" + std::to_string(j) + "`") == std::string::npos);
  }
  CHECK_EQ(std::string(epi_last_error()), mine);  // the eight failures left this thread's message alone
}
