# Programs that make the project's own fixtures. Their output is committed; tests
# regenerate it and compare, so every shipped fixture can be reproduced from source.

# The example case's meshes (config/cases/example/*.ply):
#   build/bin/make_example_case config/cases/example
add_executable(make_example_case make_example_case.cpp)
target_link_libraries(make_example_case PRIVATE Eigen3::Eigen)

# A CT of the example jaw model as a DICOM series, with its geometry (not committed: it is
# written into the build by the tests that use it):
#   build/bin/make_example_ct config/cases/example OUT_DIR
add_executable(make_example_ct make_example_ct.cpp)
target_link_libraries(make_example_ct PRIVATE Eigen3::Eigen ostd_overlay ostd_test_dicom_writer)
