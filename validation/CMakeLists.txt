# validation programs (see README)
add_executable(stability_matrix stability_matrix.cpp)
target_link_libraries(stability_matrix PRIVATE fiberstick_impact fmt::fmt)
