# The daemon's life under systemd: sd_notify (READY, WATCHDOG, RELOADING) and structured
# journal entries, both through Debian's libsystemd.
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(ostd_service systemd_notifier.cpp journal.cpp status_report.cpp)
target_link_libraries(ostd_service PUBLIC PkgConfig::LIBSYSTEMD)
