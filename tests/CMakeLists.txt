find_package(GTest REQUIRED)
include(GoogleTest)

function(fiberstick_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest_main fmt::fmt nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE
    FIBERSTICK_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
    FIBERSTICK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FIBERSTICK_BINARY="$<TARGET_FILE:fiberstick>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

fiberstick_test(test_scene fiberstick_core tomlplusplus::tomlplusplus)
fiberstick_test(test_sundials fiberstick_numerics)
fiberstick_test(test_dopri5 fiberstick_numerics Eigen3::Eigen)
fiberstick_test(test_contact_laws fiberstick_impact)
fiberstick_test(test_normal_impact fiberstick_impact)
fiberstick_test(test_oblique_impact fiberstick_impact)
fiberstick_test(test_impact_map fiberstick_impact)
fiberstick_test(test_stability fiberstick_impact)
fiberstick_test(test_cli fiberstick_impact)
fiberstick_test(test_verlet_contact fiberstick_impact)
fiberstick_test(test_flow_field fiberstick_flight)
fiberstick_test(test_flight fiberstick_flight)
fiberstick_test(test_deposit fiberstick_deposit)
add_dependencies(test_cli fiberstick)
fiberstick_test(test_run_cli fiberstick_deposit)
add_dependencies(test_run_cli fiberstick)
