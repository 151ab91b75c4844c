// One libFuzzer binary per target: OSTD_FUZZ_TARGET names it (see CMakeLists.txt).
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "tests/fuzz/fuzz_targets.hpp"

namespace {

const ostd::fuzz::Target& the_target() {
  static const ostd::fuzz::Target* target = ostd::fuzz::find_target(OSTD_FUZZ_TARGET);
  if (target == nullptr) {
    std::fprintf(stderr, "no fuzz target %s\n", OSTD_FUZZ_TARGET);
    std::abort();
  }
  return *target;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    the_target().run({reinterpret_cast<const char*>(data), size});
  } catch (const ostd::fuzz::Finding& finding) {
    // libFuzzer saves the input of a crash; what broke the rules is said first.
    std::fprintf(stderr, "ostd fuzz finding in %s: %s\n", OSTD_FUZZ_TARGET, finding.what());
    std::abort();
  }
  // Any other exception escapes: std::terminate, which libFuzzer reports as a crash.
  return 0;
}
