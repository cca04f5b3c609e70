# relume::precompute — shooting light-path trees from every key, their mixture
# denominators, tile-major gathering through Embree, and writing the cache.
add_library(relume_precompute
  src/gather.cpp
  src/keys.cpp
  src/merge_main.cpp
  src/precompute.cpp
  src/precompute_main.cpp
  src/trees.cpp)
add_library(relume::precompute ALIAS relume_precompute)
target_include_directories(relume_precompute PUBLIC include)
target_link_libraries(relume_precompute PUBLIC relume::estimator PRIVATE TBB::tbb nlohmann_json::nlohmann_json fmt::fmt)
relume_set_warnings(relume_precompute)
# The gather kernel's sqrt must vectorise (it never sees negative input).
set_source_files_properties(src/gather.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)

add_executable(relume-precompute cmd/relume-precompute.cpp)
target_link_libraries(relume-precompute PRIVATE relume::precompute)
relume_set_warnings(relume-precompute)

add_executable(relume-merge cmd/relume-merge.cpp)
target_link_libraries(relume-merge PRIVATE relume::precompute)
relume_set_warnings(relume-merge)
