// Runs every TEST registered by the harness's translation units; exit status 0 only if all pass.
#include <cstdio>
#include <cstring>
#include <exception>

#include "check.hpp"

int main(int argc, char** argv) {
  int passed = 0, failed = 0;
  for (const auto& t : harness::registry()) {
    // Arguments are name filters: a test runs when its name contains any of them (all run without).
    bool selected = argc <= 1;
    for (int a = 1; a < argc && !selected; ++a) selected = std::strstr(t.name, argv[a]) != nullptr;
    if (!selected) continue;
    harness::failures_in_test() = 0;
    try {
      t.body();
    } catch (const std::exception& e) {
      harness::fail(__FILE__, __LINE__, std::string("uncaught exception: ") + e.what());
    }
    if (harness::failures_in_test() == 0) {
      ++passed;
      std::printf("test %s ... ok\n", t.name);
    } else {
      ++failed;
      std::printf("test %s ... FAILED\n", t.name);
    }
  }
  std::printf("cpp harness: %d passed, %d failed\n", passed, failed);
  return failed == 0 && passed > 0 ? 0 : 1;
}
