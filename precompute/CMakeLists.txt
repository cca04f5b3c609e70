# relume::precompute — the bake on top of relume::transport: the cache
# directory's life (create, resume, lock, append, shard, merge), progress and
# the overnight job's programs.
add_library(relume_precompute
  src/append_settings.cpp
  src/dry_run.cpp
  src/merge_main.cpp
  src/options.cpp
  src/output_directory.cpp
  src/precompute.cpp
  src/precompute_main.cpp)
add_library(relume::precompute ALIAS relume_precompute)
target_include_directories(relume_precompute PUBLIC include)
target_link_libraries(relume_precompute PUBLIC relume::transport relume::estimator PRIVATE TBB::tbb fmt::fmt)
relume_set_warnings(relume_precompute)

add_executable(relume-precompute cmd/relume-precompute.cpp)
target_link_libraries(relume-precompute PRIVATE relume::precompute)
relume_set_warnings(relume-precompute)

add_executable(relume-merge cmd/relume-merge.cpp)
target_link_libraries(relume-merge PRIVATE relume::precompute)
relume_set_warnings(relume-merge)
