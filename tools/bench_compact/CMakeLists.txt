# Candidate compact playback representations measured on a real cache.
add_executable(relume-bench-compact bench_compact_main.cpp candidates.cpp)
target_link_libraries(relume-bench-compact PRIVATE relume::player relume::cache_format Eigen3::Eigen TBB::tbb fmt::fmt)
relume_set_warnings(relume-bench-compact)
