# Helpers shared by every test binary: temporary directories, captured log
# lines, the paths of the project's and the shared data.
add_library(relume_test_support STATIC test_support.cpp)
target_include_directories(relume_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(relume_test_support PUBLIC relume::core)
target_compile_definitions(relume_test_support PRIVATE RELUME_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
relume_set_warnings(relume_test_support)
