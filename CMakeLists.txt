# relume: precomputed global illumination for moving small lights.
# One library per top-level folder (relume::scene, relume::tools, ...); every
# executable is a thin main over its library and lands in build/bin/.
cmake_minimum_required(VERSION 3.25)
project(relume VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

option(RELUME_BUILD_TESTS "Build the GoogleTest suites" ON)
option(RELUME_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(RELUME_TSAN "Build with ThreadSanitizer (scripts/check.sh: the server's tests)" OFF)
option(RELUME_WERROR "Treat warnings as errors" OFF)
option(RELUME_CHECK_RAYS "Check every ray before Embree sees it (scene/include/relume/scene/ray_tracer.h)" ON)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(RelumeWarnings)
include(RelumeDependencies)

if(RELUME_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(RELUME_TSAN)
  if(RELUME_SANITIZE)
    message(FATAL_ERROR "RELUME_TSAN and RELUME_SANITIZE: ThreadSanitizer cannot be combined with ASan")
  endif()
  add_compile_options(-fsanitize=thread)
  add_link_options(-fsanitize=thread)
endif()

add_subdirectory(core)
add_subdirectory(scene)
# cache_format depends on nothing else of ours.
if(EXISTS ${PROJECT_SOURCE_DIR}/cache_format/CMakeLists.txt)
  add_subdirectory(cache_format)
endif()
add_subdirectory(estimator)
add_subdirectory(transport)
add_subdirectory(precompute)
add_subdirectory(player)
add_subdirectory(compact)
add_subdirectory(live)
add_subdirectory(view)
add_subdirectory(tools)

# The module graph (drawn in README.md, "Layout"), checked at configure time:
# cmake/RelumeModules.cmake lists every library and the edges it may have,
# and stops configuration naming any other.
include(RelumeModules)
relume_check_module_graph()

if(RELUME_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
