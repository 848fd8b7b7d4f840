// A minimal test registry for the C++ harness: TEST(name) { CHECK(...); } and a main that runs them all
// and prints "N passed, N failed" (the closing line the tests read).
#pragma once

#include <cmath>
#include <cstdio>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

namespace harness {

struct Test {
  const char* name;
  std::function<void()> body;
};

inline std::vector<Test>& registry() {
  static std::vector<Test> r;
  return r;
}

inline int& failures_in_test() {
  static int n = 0;
  return n;
}

struct Register {
  Register(const char* name, std::function<void()> body) { registry().push_back({name, std::move(body)}); }
};

inline void fail(const char* file, int line, const std::string& what) {
  std::fprintf(stderr, "  FAILED %s:%d: %s\n", file, line, what.c_str());
  ++failures_in_test();
}

}  // namespace harness

#define HARNESS_CAT2(a, b) a##b
#define HARNESS_CAT(a, b) HARNESS_CAT2(a, b)
#define TEST(name)                                                                        \
  static void name();                                                                     \
  static harness::Register HARNESS_CAT(register_, name)(#name, name);                     \
  static void name()

#define CHECK(cond)                                                      \
  do {                                                                   \
    if (!(cond)) harness::fail(__FILE__, __LINE__, "CHECK(" #cond ")"); \
  } while (0)

#define CHECK_EQ(a, b)                                                                       \
  do {                                                                                       \
    auto va_ = (a);                                                                          \
    auto vb_ = (b);                                                                          \
    if (!(va_ == vb_)) {                                                                     \
      std::ostringstream os_;                                                                \
      os_ << "CHECK_EQ(" #a ", " #b "): " << va_ << " != " << vb_;                           \
      harness::fail(__FILE__, __LINE__, os_.str());                                          \
    }                                                                                        \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                                \
  do {                                                                                       \
    double va_ = (a), vb_ = (b), tol_ = (tol);                                               \
    if (!(std::fabs(va_ - vb_) <= tol_)) {                                                   \
      std::ostringstream os_;                                                                \
      os_.precision(17);                                                                     \
      os_ << "CHECK_NEAR(" #a ", " #b "): " << va_ << " vs " << vb_ << " (tol " << tol_ << ")"; \
      harness::fail(__FILE__, __LINE__, os_.str());                                          \
    }                                                                                        \
  } while (0)

/// The message contains `needle`.
#define CHECK_CONTAINS(message, needle)                                                          \
  do {                                                                                           \
    std::string m_ = (message);                                                                  \
    if (m_.find(needle) == std::string::npos)                                                    \
      harness::fail(__FILE__, __LINE__, std::string("message \"") + m_ + "\" lacks \"" + (needle) + "\""); \
  } while (0)
