# relume::tools — the reference path tracer and the programs around the
# product (scene generation, cache inspection, image comparison, benchmarks,
# fuzzing). vdb_io.cpp is the only file with OpenVDB headers.
add_library(relume_tools
  src/compare.cpp
  src/inspect.cpp
  src/make_scene_main.cpp
  src/plot.cpp
  src/reference.cpp
  src/reference_main.cpp
  src/vdb_io.cpp)
add_library(relume::tools ALIAS relume_tools)
target_include_directories(relume_tools PUBLIC include)
target_link_libraries(relume_tools PUBLIC relume::scene
  PRIVATE relume::player relume::cache_format OpenVDB::openvdb TBB::tbb nlohmann_json::nlohmann_json
  xxHash::xxhash fmt::fmt)
relume_set_warnings(relume_tools)
# OpenVDB's templates under the sanitizers take minutes to compile (8 at -O1
# -g1, the sanitizer build's longest file by far), so vdb_io.cpp is compiled
# uninstrumented there, and unoptimised (-O0: 25 s against 38 at -O1): it is
# thin glue over OpenVDB (a Debian library, itself uninstrumented), and the
# only VDB files it reads are relume's own, small, in tests.
if(RELUME_SANITIZE)
  set_source_files_properties(src/vdb_io.cpp PROPERTIES COMPILE_OPTIONS
    "-g0;-O0;-fno-sanitize=address,undefined")
endif()

foreach(program relume-reference relume-make-scene relume-inspect relume-compare)
  add_executable(${program} cmd/${program}.cpp)
  target_link_libraries(${program} PRIVATE relume::tools)
  relume_set_warnings(${program})
endforeach()

# The bundled default scene, generated at build time (nothing binary is committed).
set(RELUME_DEFAULT_SCENE ${PROJECT_BINARY_DIR}/scenes/cornell-box.gltf CACHE INTERNAL "")
add_custom_command(OUTPUT ${RELUME_DEFAULT_SCENE}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/scenes
  COMMAND relume-make-scene ${RELUME_DEFAULT_SCENE}
  DEPENDS relume-make-scene
  COMMENT "Writing the default scene ${RELUME_DEFAULT_SCENE}")
add_custom_target(default_scene ALL DEPENDS ${RELUME_DEFAULT_SCENE})

add_subdirectory(fuzz)
add_subdirectory(evaluate)
add_subdirectory(bench_view)
# The benchmarks: no test runs them, so the sanitizer build of scripts/check.sh
# leaves them out (Eigen and TBB templates under ASan + UBSan cost minutes).
option(RELUME_BUILD_BENCHMARKS "Build the relume-bench-* programs" ON)
if(RELUME_BUILD_BENCHMARKS)
  add_subdirectory(bench_precompute)
  add_subdirectory(bench_cache)
  add_subdirectory(bench_player)
  add_subdirectory(bench_compact)
  add_subdirectory(bench_online)
  add_subdirectory(bench_compact_kernel)
endif()
