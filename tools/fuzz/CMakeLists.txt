# libFuzzer targets. They need clang (Debian's clang-14 with libclang-rt-14-dev):
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DRELUME_FUZZ=ON \
#     -DRELUME_BUILD_TESTS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo
#   cmake --build build-fuzz --target relume-fuzz-cache-metadata relume-fuzz-gltf-loader -j2
option(RELUME_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(NOT RELUME_FUZZ)
  return()
endif()
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "RELUME_FUZZ=ON needs clang: configure with CC=clang-14 CXX=clang++-14")
endif()

# The library under test gets coverage instrumentation and the sanitizers;
# the target itself links libFuzzer's main.
set(RELUME_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined)
target_compile_options(relume_cache_format PRIVATE -fsanitize=fuzzer-no-link ${RELUME_FUZZ_SANITIZERS})
target_compile_options(relume_scene PRIVATE -fsanitize=fuzzer-no-link ${RELUME_FUZZ_SANITIZERS})

add_executable(relume-fuzz-cache-metadata fuzz_cache_metadata.cpp)
target_link_libraries(relume-fuzz-cache-metadata PRIVATE relume::cache_format xxHash::xxhash)
target_compile_definitions(relume-fuzz-cache-metadata PRIVATE RELUME_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_options(relume-fuzz-cache-metadata PRIVATE -fsanitize=fuzzer ${RELUME_FUZZ_SANITIZERS})
target_link_options(relume-fuzz-cache-metadata PRIVATE -fsanitize=fuzzer ${RELUME_FUZZ_SANITIZERS})
relume_set_warnings(relume-fuzz-cache-metadata)

# The glTF loader (relume::scene; tinygltf itself is Debian's shared library,
# so only relume's code is instrumented for coverage).
add_executable(relume-fuzz-gltf-loader fuzz_gltf_loader.cpp)
target_link_libraries(relume-fuzz-gltf-loader PRIVATE relume::scene)
target_compile_options(relume-fuzz-gltf-loader PRIVATE -fsanitize=fuzzer ${RELUME_FUZZ_SANITIZERS})
target_link_options(relume-fuzz-gltf-loader PRIVATE -fsanitize=fuzzer ${RELUME_FUZZ_SANITIZERS})
relume_set_warnings(relume-fuzz-gltf-loader)
