#pragma once
// A minimal test harness: TEST(name) registers a case, CHECK/CHECK_NEAR record failures.
#include <cmath>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

namespace test {

struct Case {
  const char* name;
  std::function<void()> body;
};
std::vector<Case>& registry();
extern int failures_in_case;

struct Register {
  Register(const char* name, std::function<void()> body) { registry().push_back({name, std::move(body)}); }
};

inline void fail(const char* file, int line, const std::string& what) {
  ++failures_in_case;
  std::cerr << "  " << file << ":" << line << ": " << what << "\n";
}

}  // namespace test

#define TEST_CONCAT2(a, b) a##b
#define TEST_CONCAT(a, b) TEST_CONCAT2(a, b)
#define TEST(name)                                                        \
  static void name();                                                     \
  static test::Register TEST_CONCAT(register_, name)(#name, &name);       \
  static void name()
#define CHECK(cond) \
  do {              \
    if (!(cond)) test::fail(__FILE__, __LINE__, "CHECK(" #cond ")"); \
  } while (0)
#define CHECK_NEAR(a, b, tol)                                                                           \
  do {                                                                                                  \
    const double va_ = (a), vb_ = (b);                                                                  \
    if (!(std::abs(va_ - vb_) <= (tol)))                                                                \
      test::fail(__FILE__, __LINE__, std::string(#a " = ") + std::to_string(va_) + ", " #b " = " +      \
                                         std::to_string(vb_) + ", tolerance " + std::to_string(tol));   \
  } while (0)
