configure_file(version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/fiberstick_version.hpp)
add_executable(fiberstick fiberstick.cpp report.cpp oblique_report.cpp bench.cpp bench_flight.cpp bench_oblique.cpp flight_commands.cpp)
target_include_directories(fiberstick PRIVATE ${CMAKE_CURRENT_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(fiberstick PRIVATE fiberstick_impact fiberstick_flight CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
