# relume::player — playback of a cache for any lights. Depends on the estimator
# (hence scene and cache_format), never on precompute.
add_library(relume_player
  src/compact_build.cpp
  src/compact_kernel.cpp
  src/compact_main.cpp
  src/player.cpp
  src/player_main.cpp
  src/trajectory.cpp)
add_library(relume::player ALIAS relume_player)
target_include_directories(relume_player PUBLIC include)
target_link_libraries(relume_player PUBLIC relume::estimator PRIVATE TBB::tbb fmt::fmt Eigen3::Eigen)
relume_set_warnings(relume_player)
# The compact kernels' scalar and AVX paths promise the same bits: no FMA contraction.
set_source_files_properties(src/compact_kernel.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

add_executable(relume-player cmd/relume-player.cpp)
target_link_libraries(relume-player PRIVATE relume::player)
relume_set_warnings(relume-player)

add_executable(relume-compact cmd/relume-compact.cpp)
target_link_libraries(relume-compact PRIVATE relume::player)
relume_set_warnings(relume-compact)
