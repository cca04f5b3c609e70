# The online-mode benchmark builds its caches with the precompute library and
# drives the live engine; relume-player (table 3) runs as a child.
add_executable(relume-bench-online bench_online_main.cpp tables.cpp)
target_link_libraries(relume-bench-online PRIVATE relume::live relume::player relume::precompute
  relume::transport relume::scene TBB::tbb fmt::fmt)
relume_set_warnings(relume-bench-online)
