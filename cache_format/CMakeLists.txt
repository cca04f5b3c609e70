# relume::cache_format — the on-disk cache (docs/cache-format.md): RGBE codec,
# validating parsers, the memory-mapping reader, the atomic writer, shard
# merging and verification.
# It depends on nothing else of ours (third party: xxHash, fmt).
add_library(relume_cache_format
  src/compact.cpp
  src/directory.cpp
  src/errors.cpp
  src/io.cpp
  src/merge.cpp
  src/parse.cpp
  src/reader.cpp
  src/reseal.cpp
  src/rgbe.cpp
  src/verify.cpp
  src/writer.cpp)
add_library(relume::cache_format ALIAS relume_cache_format)
target_include_directories(relume_cache_format PUBLIC include)
target_link_libraries(relume_cache_format PRIVATE xxHash::xxhash fmt::fmt Imath::Imath)
relume_set_warnings(relume_cache_format)
# The RGBE kernels must not contract a·b + c into FMA: the scalar and AVX2
# paths promise bit-identical results.
set_source_files_properties(src/rgbe.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
