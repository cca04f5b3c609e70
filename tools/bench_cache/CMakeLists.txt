# relume-bench-cache: cache_format measurements (docs/benchmarks.md).
add_executable(relume-bench-cache bench_cache_main.cpp tables.cpp)
target_link_libraries(relume-bench-cache PRIVATE relume::cache_format relume::core Threads::Threads)
relume_set_warnings(relume-bench-cache)
