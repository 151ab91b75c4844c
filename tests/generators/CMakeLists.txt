# Programs that make the project's own fixtures. Their output is committed; tests
# regenerate it and compare, so every shipped fixture can be reproduced from source.

# The example case's meshes (config/cases/example/*.ply):
#   build/bin/make_example_case config/cases/example
add_executable(make_example_case make_example_case.cpp)
target_link_libraries(make_example_case PRIVATE Eigen3::Eigen)
