#pragma once
// A pushed bundle travels as a tar stream (libarchive) from the laptop to the box. The box
// unpacks it only after checking every entry: regular files and folders only (no links,
// devices or FIFOs), relative paths that stay inside it, and limits on the total size and
// the number of entries, so that a bad bundle is refused before anything of it is used.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace ostd::push {

struct BundleLimits {
  uint64_t max_bytes = uint64_t{512} << 20;  // the files' total size
  uint64_t max_entries = 10000;
};

// Writes a tar of `items` to `fd`: a file as its name at the top, a folder with its whole
// tree under its name. Throws ostd::Error naming an item that is missing, a link, or not a
// file or folder.
void write_bundle(int fd, const std::vector<std::filesystem::path>& items);

// Reads a tar (or any archive libarchive reads, compressed or not) from `fd` into the empty
// folder `into`. Throws ostd::Error naming the first entry that breaks a rule, e.g.
// "bundle: cases/x/jaw.ply: a symbolic link (only files and folders are taken)"; `into` may
// then hold part of the bundle and is the caller's to remove.
void read_bundle(int fd, const std::filesystem::path& into, const BundleLimits& limits);

}  // namespace ostd::push
