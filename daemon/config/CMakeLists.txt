# TOML config and case files → the plain structs of config.hpp and case.hpp. Only this
# library sees TOML; every other module reads the structs.
#   toml_checker  the generic part: typed readers, bounds, unknown keys, the file driver
#   config_parser the config file;  case_parser the case file;  placement their geometry
#   tool_parser   the handpiece's tool file and its pivot calibration
add_library(ostd_config STATIC toml_checker.cpp config_parser.cpp case_parser.cpp placement.cpp
  tool_parser.cpp)
target_link_libraries(ostd_config
  PUBLIC ostd_common
  PRIVATE tomlplusplus::tomlplusplus)
