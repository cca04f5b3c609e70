# relume::live — growing a cache while it plays (relume-player --online,
# relume-view --grow): coverage threshold, near-key test, interrupted-layer
# recovery, the append by a child relume-precompute and the reopening; and
# relume-player, whose main both plays and grows.
add_library(relume_live
  src/error_estimate.cpp
  src/growth.cpp
  src/live_engine.cpp
  src/online_playback.cpp
  src/player_main.cpp
  src/write_behind.cpp)
add_library(relume::live ALIAS relume_live)
target_include_directories(relume_live PUBLIC include)
target_link_libraries(relume_live PUBLIC relume::player relume::transport PRIVATE fmt::fmt TBB::tbb)
target_include_directories(relume_live PRIVATE src)
relume_set_warnings(relume_live)

add_executable(relume-player cmd/relume-player.cpp)
target_link_libraries(relume-player PRIVATE relume::live)
relume_set_warnings(relume-player)
