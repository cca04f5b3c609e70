# relume::compact — building a cache's compact part (compact.rlc): the
# low-rank factoring of every tile and relume-compact. Eigen is used here
# alone; the player plays the part with its own kernel.
add_library(relume_compact
  src/compact_build.cpp
  src/compact_factor.cpp
  src/compact_main.cpp
  src/compact_products.cpp)
add_library(relume::compact ALIAS relume_compact)
target_include_directories(relume_compact PUBLIC include)
target_link_libraries(relume_compact PUBLIC relume::player PRIVATE TBB::tbb fmt::fmt Eigen3::Eigen)
target_include_directories(relume_compact PRIVATE src)
relume_set_warnings(relume_compact)

# The factoring's products (compact_products.cpp) again, compiled for wider
# vectors: AVX2 + FMA (8 lanes) and AVX-512 (16). Each build a shared library
# of its own, every symbol hidden and bound locally (-Bsymbolic), so that its
# code runs only through its entry point (productKernelsAvx2,
# productKernelsAvx512), which the factoring calls where the CPU has the
# instructions. The file has no Eigen: each build compiles in seconds. The
# sanitizer builds leave them out (the same source is checked there in its
# portable build).
# Its vector types never cross a call that is not inlined within the file (all
# its functions are internal), so that GCC's note on their calling convention
# (-Wpsabi) does not apply.
set_source_files_properties(src/compact_products.cpp PROPERTIES COMPILE_OPTIONS
  "-ffp-contract=fast;-Wno-psabi")
function(relume_compact_products_build name function width define)
  add_library(relume_compact_${name} SHARED src/compact_products.cpp)
  target_compile_definitions(relume_compact_${name} PRIVATE RELUME_PRODUCTS_FUNCTION=${function}
    RELUME_PRODUCTS_WIDTH=${width})
  target_compile_options(relume_compact_${name} PRIVATE ${ARGN} -fvisibility=hidden
    -fvisibility-inlines-hidden)
  set(map ${CMAKE_CURRENT_SOURCE_DIR}/src/compact_${name}.map)
  target_link_options(relume_compact_${name} PRIVATE -Wl,-Bsymbolic -Wl,--version-script=${map})
  set_target_properties(relume_compact_${name} PROPERTIES LINK_DEPENDS ${map})
  target_include_directories(relume_compact_${name} PRIVATE src)
  relume_set_warnings(relume_compact_${name})
  target_link_libraries(relume_compact PRIVATE relume_compact_${name})
  target_compile_definitions(relume_compact PRIVATE ${define})
endfunction()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND NOT RELUME_SANITIZE AND NOT RELUME_TSAN)
  relume_compact_products_build(avx2 productKernelsAvx2 8 RELUME_HAVE_COMPACT_AVX2 -mavx2 -mfma)
  # The Skylake-X set (cpu::hasAvx512Skx).
  relume_compact_products_build(avx512 productKernelsAvx512 16 RELUME_HAVE_COMPACT_AVX512
    -mavx2 -mfma -mf16c -mavx512f -mavx512cd -mavx512dq -mavx512bw -mavx512vl)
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
