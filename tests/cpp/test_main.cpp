#include "check.h"

namespace test {
std::vector<Case>& registry() {
  static std::vector<Case> cases;
  return cases;
}
int failures_in_case = 0;
}  // namespace test

// verletpp_tests [NAME]: every case, or the one named (ctest runs each case on its own).
int main(int argc, char** argv) {
  const std::string only = argc > 1 ? argv[1] : "";
  int passed = 0, failed = 0;
  for (const test::Case& c : test::registry()) {
    if (!only.empty() && only != c.name) continue;
    test::failures_in_case = 0;
    c.body();
    if (test::failures_in_case == 0) {
      ++passed;
      std::cout << "PASS " << c.name << "\n";
    } else {
      ++failed;
      std::cout << "FAIL " << c.name << "\n";
    }
  }
  std::cout << passed << " passed, " << failed << " failed\n";
  return failed == 0 && passed > 0 ? 0 : 1;
}
