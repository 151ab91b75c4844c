#pragma once
// The box's pushed configs: DIR/releases/<id>/ each hold a whole config (ostd.toml and
// what it names relatively), DIR/current and DIR/previous are symbolic links to two of
// them (current may point at /etc/ostd, the factory config, until the first push). The
// daemon runs DIR/current/ostd.toml. A switch replaces a link by rename(2), so a reader
// sees the old release or the new one, never a mix, even across a power cut.
#include <filesystem>
#include <optional>
#include <string>

namespace ostd::push {

class Releases {
 public:
  explicit Releases(std::filesystem::path dir);

  const std::filesystem::path& dir() const { return dir_; }
  std::filesystem::path current() const;                  // the folder current points at
  std::optional<std::filesystem::path> previous() const;  // none before the second push

  // A new, empty folder to build a release in (DIR/staging-<id>); Throws ostd::Error.
  std::filesystem::path make_staging() const;
  // Copies the current release's files into `staging`, so that a push of one file keeps
  // the rest of what runs.
  void copy_current_into(const std::filesystem::path& staging) const;
  // Moves `staging` to releases/<id>, points previous at what current pointed at and
  // current at the new release. Returns the new release's folder.
  std::filesystem::path commit(const std::filesystem::path& staging);
  // Swaps current and previous. Throws ostd::Error when there is no previous.
  void rollback();
  // Puts current (and previous) back as they were before commit(): for a release the
  // daemon refused after the switch.
  void restore(const std::filesystem::path& current,
               const std::optional<std::filesystem::path>& previous);
  // Removes releases and staging folders other than current, previous and the `keep`
  // newest.
  void prune(int keep = 5) const;

 private:
  void point(const std::string& link, const std::filesystem::path& target) const;
  std::filesystem::path dir_;
};

}  // namespace ostd::push
