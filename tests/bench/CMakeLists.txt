find_package(benchmark REQUIRED)
add_executable(bench_pipeline bench_pipeline.cpp)
target_link_libraries(bench_pipeline PRIVATE benchmark::benchmark ostd_app)
target_compile_definitions(bench_pipeline PRIVATE OSTD_SOURCE_DIR="${OSTD_SOURCE_DIR}")
