add_executable(relume-bench-precompute bench_precompute_main.cpp tables.cpp)
target_link_libraries(relume-bench-precompute PRIVATE relume::precompute relume::scene TBB::tbb)
relume_set_warnings(relume-bench-precompute)
