# The player benchmark builds its caches with the precompute library; the
# player itself never depends on precompute.
add_executable(relume-bench-player bench_player_main.cpp tables.cpp direct_table.cpp walk_table.cpp)
target_link_libraries(relume-bench-player PRIVATE relume::compact relume::player relume::precompute relume::scene relume::cache_format TBB::tbb fmt::fmt)
relume_set_warnings(relume-bench-player)
