# One GoogleTest binary per library; every case is visible to ctest.
include(GoogleTest)

# relume_add_test_binary(NAME SOURCES... LIBS ...)
function(relume_add_test_binary name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    RELUME_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RELUME_BINARY_DIR="${PROJECT_BINARY_DIR}")
  relume_set_warnings(${name})
  # Under the sanitizers the test files themselves get ASan alone: UBSan's
  # checks make each of them take 60 % longer to compile (gltf_test.cpp: 25 s
  # against 16 s), and the code they are there for, the product's, is compiled
  # with both in its libraries.
  if(RELUME_SANITIZE)
    target_compile_options(${name} PRIVATE -fno-sanitize=undefined)
  endif()
  # In Release the test files are compiled at -O1 (gltf_test.cpp: 10.6 s
  # against 17.3 s at -O3): what they test, the libraries and programs, keeps
  # the build's own optimisation; the test code around it is not what is timed.
  if(CMAKE_BUILD_TYPE STREQUAL "Release")
    target_compile_options(${name} PRIVATE -O1)
  endif()
  gtest_discover_tests(${name} WORKING_DIRECTORY ${PROJECT_BINARY_DIR} DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS ${name})
endfunction()

add_subdirectory(support)
add_subdirectory(core)
add_subdirectory(scene)
add_subdirectory(estimator)
add_subdirectory(tools)
add_subdirectory(transport)
add_subdirectory(precompute)
add_subdirectory(player)
add_subdirectory(compact)
add_subdirectory(live)
add_subdirectory(view)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/cache_format/CMakeLists.txt)
  add_subdirectory(cache_format)
endif()

# The module graph refuses an edge outside it (cmake/RelumeModules.cmake).
add_test(NAME cmake.module_graph
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/module_graph/module_graph_test.sh ${PROJECT_SOURCE_DIR}
    ${CMAKE_CURRENT_BINARY_DIR}/module-graph-work)
set_tests_properties(cmake.module_graph PROPERTIES LABELS cli TIMEOUT 120)
