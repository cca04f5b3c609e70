# relume::compact — building a cache's compact part (compact.rlc): the
# low-rank factoring of every tile and relume-compact. Eigen is used here
# alone; the player plays the part with its own kernel.
add_library(relume_compact
  src/compact_build.cpp
  src/compact_factor.cpp
  src/compact_main.cpp)
add_library(relume::compact ALIAS relume_compact)
target_include_directories(relume_compact PUBLIC include)
target_link_libraries(relume_compact PUBLIC relume::player PRIVATE TBB::tbb fmt::fmt Eigen3::Eigen)
target_include_directories(relume_compact PRIVATE src)
relume_set_warnings(relume_compact)

# The factoring again, compiled for AVX2 + FMA (Eigen chooses its kernels at
# compile time: twice as fast here). A shared library of its own, every
# symbol hidden and bound locally (-Bsymbolic), so that its code runs only
# through factorImageMatrixAvx2, which the build calls where the CPU has AVX2
# and FMA. The sanitizer build leaves it out (the same source is checked there
# in its portable build, and Eigen under ASan costs minutes).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND NOT RELUME_SANITIZE AND NOT RELUME_TSAN)
  add_library(relume_compact_avx2 SHARED src/compact_factor.cpp)
  target_compile_definitions(relume_compact_avx2 PRIVATE RELUME_FACTOR_FUNCTION=factorImageMatrixAvx2)
  target_compile_options(relume_compact_avx2 PRIVATE -mavx2 -mfma -fvisibility=hidden
    -fvisibility-inlines-hidden)
  target_link_options(relume_compact_avx2 PRIVATE -Wl,-Bsymbolic
    -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/src/compact_avx2.map)
  set_target_properties(relume_compact_avx2 PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/compact_avx2.map)
  target_include_directories(relume_compact_avx2 PRIVATE src)
  target_link_libraries(relume_compact_avx2 PRIVATE relume::estimator Eigen3::Eigen)
  relume_set_warnings(relume_compact_avx2)
  target_link_libraries(relume_compact PRIVATE relume_compact_avx2)
  target_compile_definitions(relume_compact PRIVATE RELUME_HAVE_COMPACT_AVX2)
endif()

add_executable(relume-compact cmd/relume-compact.cpp)
target_link_libraries(relume-compact PRIVATE relume::compact)
relume_set_warnings(relume-compact)

# Under the sanitizers, Eigen's templates with full debug information make
# these files take minutes each: line tables only (-g1).
if(RELUME_SANITIZE)
  set_source_files_properties(src/compact_factor.cpp src/compact_build.cpp PROPERTIES
    COMPILE_OPTIONS -g1)
endif()
