# The control socket in /run/ostd: its JSON protocol, the daemon's server and the
# `ostdctl` client.
add_library(ostd_control control_protocol.cpp control_server.cpp)
target_link_libraries(ostd_control PUBLIC nlohmann_json::nlohmann_json PRIVATE ostd_common)

add_executable(ostdctl ostdctl_main.cpp)
target_link_libraries(ostdctl PRIVATE ostd_control ostd_common CLI11::CLI11)
