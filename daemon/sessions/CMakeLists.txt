# Training sessions: what `ostd run` records and `ostd replay` and `ostd report` read.
# SQLite (Debian's libsqlite3) is the file: documented tables any tool can query, and a
# power cut that loses the last commit, never the file.
add_library(ostd_sessions STATIC session_file.cpp)
target_link_libraries(ostd_sessions PUBLIC ostd_common Eigen3::Eigen PRIVATE SQLite::SQLite3)

# The replay draws with the renderer; kept apart so that the file needs no GL.
add_library(ostd_session_replay STATIC replay.cpp)
target_link_libraries(ostd_session_replay
  PUBLIC ostd_sessions ostd_model ostd_overlay ostd_guidance ostd_config ostd_common ostd_opencv
  Eigen3::Eigen)

# The instructor's report: cairo (Debian's libcairo2) draws the same page as PDF or PNG.
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo cairo-pdf cairo-png)
add_library(ostd_session_report STATIC report.cpp)
target_link_libraries(ostd_session_report
  PUBLIC ostd_sessions ostd_common PRIVATE PkgConfig::CAIRO nlohmann_json::nlohmann_json)
