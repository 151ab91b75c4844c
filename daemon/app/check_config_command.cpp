#include <fstream>
#include <iostream>
#include <regex>
#include <string>

#include "daemon/app/commands.hpp"
#include "daemon/app/session.hpp"
#include "daemon/calibration/calibration_file.hpp"
#include "daemon/common/error.hpp"
#include "daemon/config/config_parser.hpp"

namespace ostd::app {
namespace {

// The line of a top-level `key = ...` in the config, so that a problem inside the file
// it names (a calibration, a case) is reported at the line that brought that file in.
int line_of_key(const std::filesystem::path& file, const std::string& key) {
  std::ifstream in(file);
  const std::regex pattern("^\\s*\"?" + key + "\"?\\s*=");
  std::string text;
  for (int line = 1; std::getline(in, text); ++line) {
    if (std::regex_search(text, pattern)) return line;
  }
  return 0;
}

}  // namespace

int check_config_command(const std::filesystem::path& file) {
  config::Parsed<config::Config> parsed = config::parse_config_file(file);
  for (const config::Diagnostic& d : parsed.problems) std::cout << d.to_string() << '\n';
  if (!parsed.problems.empty() || !parsed.value) return 1;

  // A config is only valid if what it names can be used: the calibration and the case.
  int problems = 0;
  const config::Config& cfg = *parsed.value;
  try {
    (void)calibration::load_calibration(cfg.calibration_file);
  } catch (const Error& e) {
    std::cout << file.string() << ':' << line_of_key(file, "calibration")
              << ": calibration: " << e.what() << '\n';
    ++problems;
  }
  config::Parsed<config::Case> c = config::parse_case_file(cfg.case_file, cfg.tracking.dictionary);
  for (const config::Diagnostic& d : c.problems) {
    std::cout << d.to_string() << '\n';
    ++problems;
  }
  if (c.problems.empty() && c.value) {
    try {
      (void)load_scene(*c.value);
    } catch (const Error& e) {
      std::cout << file.string() << ':' << line_of_key(file, "case") << ": case: " << e.what()
                << '\n';
      ++problems;
    }
  }
  std::cout.flush();
  return problems == 0 ? 0 : 1;
}

}  // namespace ostd::app
