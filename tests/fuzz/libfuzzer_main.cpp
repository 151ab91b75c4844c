// One libFuzzer binary per target, fuzz_<target>: the target is the binary's name (see
// CMakeLists.txt), taken when libFuzzer starts.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "tests/fuzz/fuzz_targets.hpp"

namespace {

const ostd::fuzz::Target* g_target = nullptr;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv) {
  const std::string name = *argc > 0 ? std::filesystem::path((*argv)[0]).filename().string() : "";
  constexpr std::string_view kPrefix = "fuzz_";
  if (name.rfind(kPrefix, 0) == 0) g_target = ostd::fuzz::find_target(name.substr(kPrefix.size()));
  if (g_target == nullptr) {
    std::fprintf(stderr, "%s: not the name of a fuzz target (fuzz_<target>)\n", name.c_str());
    std::abort();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    g_target->run({reinterpret_cast<const char*>(data), size});
  } catch (const ostd::fuzz::Finding& finding) {
    // libFuzzer saves the input of a crash; what broke the rules is said first.
    std::fprintf(stderr, "ostd fuzz finding in %s: %s\n", std::string(g_target->name).c_str(),
                 finding.what());
    std::abort();
  }
  // Any other exception escapes: std::terminate, which libFuzzer reports as a crash.
  return 0;
}
