#pragma once
// The fuzz targets: one per reader of a file the box takes (configs, cases, calibrations,
// each mesh format, pose files, SPAAM points, images), as libFuzzer drives them in
// `make fuzz` and as test_fuzz_regressions replays their seeds and findings in
// `make test`. A target passes an input when the reader takes it or refuses it with an
// ostd::Error that names the file; anything else is a finding: another exception, a
// refusal that does not name the file, a crash, a hang, a sanitizer report.
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace ostd::fuzz {

// A refusal that breaks the rules (it does not name the file), or a value handed on that
// the reader's own checks should have refused.
class Finding : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

struct Target {
  std::string_view name;
  // One input: true when the reader took it, false when it refused it by name. Throws
  // Finding, or lets what the reader threw that is not an ostd::Error escape (libFuzzer
  // reports both as crashes).
  bool (*run)(std::string_view input);
};

std::span<const Target> targets();
const Target* find_target(std::string_view name);

// The seed inputs of a target, made from the shipped files (the config, the example case
// and its meshes, the paper's calibration, the example's pictures): small, so that the
// fuzzer spends its time on mutations, and valid, so that it starts deep in each reader.
std::vector<std::string> seeds(std::string_view target);

}  // namespace ostd::fuzz
