find_package(benchmark REQUIRED)
add_executable(bench_impact bench_impact.cpp)
target_link_libraries(bench_impact PRIVATE fiberstick_impact benchmark::benchmark fmt::fmt)
