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

# The factoring again, compiled for wider vectors (Eigen chooses its kernels at
# compile time: AVX2 + FMA twice as fast as SSE2 here, AVX-512 about twice
# again). Each build a shared library of its own, every symbol hidden and
# bound locally (-Bsymbolic), so that its code runs only through its entry
# point (factorImageMatrixAvx2, factorImageMatrixAvx512), which the build
# calls where the CPU has the instructions. The sanitizer build leaves them
# out (the same source is checked there in its portable build, and Eigen
# under ASan costs minutes).
function(relume_compact_factor_build name function define)
  add_library(relume_compact_${name} SHARED src/compact_factor.cpp)
  target_compile_definitions(relume_compact_${name} PRIVATE RELUME_FACTOR_FUNCTION=${function})
  target_compile_options(relume_compact_${name} PRIVATE ${ARGN} -fvisibility=hidden
    -fvisibility-inlines-hidden)
  set(map ${CMAKE_CURRENT_SOURCE_DIR}/src/compact_${name}.map)
  target_link_options(relume_compact_${name} PRIVATE -Wl,-Bsymbolic -Wl,--version-script=${map})
  set_target_properties(relume_compact_${name} PROPERTIES LINK_DEPENDS ${map})
  target_include_directories(relume_compact_${name} PRIVATE src)
  target_link_libraries(relume_compact_${name} PRIVATE relume::estimator Eigen3::Eigen)
  relume_set_warnings(relume_compact_${name})
  target_link_libraries(relume_compact PRIVATE relume_compact_${name})
  target_compile_definitions(relume_compact PRIVATE ${define})
endfunction()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND NOT RELUME_SANITIZE AND NOT RELUME_TSAN)
  relume_compact_factor_build(avx2 factorImageMatrixAvx2 RELUME_HAVE_COMPACT_AVX2 -mavx2 -mfma)
  # The Skylake-X set (cpu::hasAvx512Skx). GCC 12's AVX-512 intrinsics start
  # from _mm512_undefined_ps(), which its -Wmaybe-uninitialized reports inside
  # Eigen's packet transposes: off here.
  relume_compact_factor_build(avx512 factorImageMatrixAvx512 RELUME_HAVE_COMPACT_AVX512
    -mavx2 -mfma -mf16c -mavx512f -mavx512cd -mavx512dq -mavx512bw -mavx512vl
    -Wno-maybe-uninitialized)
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
