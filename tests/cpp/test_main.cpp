#include "check.h"

namespace test {
std::vector<Case>& registry() {
  static std::vector<Case> cases;
  return cases;
}
int failures_in_case = 0;
}  // namespace test

int main() {
  int passed = 0, failed = 0;
  for (const test::Case& c : test::registry()) {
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
