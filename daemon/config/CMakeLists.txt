# TOML config and case files → the plain structs of config.hpp and case.hpp. Only this
# library sees TOML; every other module reads the structs.
add_library(ostd_config STATIC config_parser.cpp)
target_link_libraries(ostd_config
  PUBLIC ostd_common
  PRIVATE tomlplusplus::tomlplusplus)
