// make_fuzz_corpus DIR: writes each fuzz target's seeds to DIR/<target>/seed-N, where
// `make fuzz` starts libFuzzer from (it adds what it finds to the same folder).
#include <filesystem>
#include <fstream>
#include <iostream>

#include "tests/fuzz/fuzz_targets.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_fuzz_corpus DIR\n";
    return 2;
  }
  try {
    for (const ostd::fuzz::Target& target : ostd::fuzz::targets()) {
      const std::filesystem::path dir = std::filesystem::path(argv[1]) / std::string(target.name);
      std::filesystem::create_directories(dir);
      const std::vector<std::string> seeds = ostd::fuzz::seeds(target.name);
      for (std::size_t i = 0; i < seeds.size(); ++i) {
        std::ofstream(dir / ("seed-" + std::to_string(i)), std::ios::binary) << seeds[i];
      }
      std::cout << dir.string() << ": " << seeds.size() << " seeds\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "make_fuzz_corpus: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
