# relume::player — playback of a cache for any lights: weights, direct light,
# the exact, progressive and compact combine, trajectories, frame files and
# the playback loop. Depends on the estimator (hence scene and cache_format),
# never on precompute.
add_library(relume_player
  src/compact_kernel.cpp
  src/playback.cpp
  src/player.cpp
  src/surface_frames.cpp
  src/trajectory.cpp
  src/visibility_raster.cpp)
add_library(relume::player ALIAS relume_player)
target_include_directories(relume_player PUBLIC include)
target_link_libraries(relume_player PUBLIC relume::estimator PRIVATE TBB::tbb fmt::fmt)
target_include_directories(relume_player PRIVATE src)
relume_set_warnings(relume_player)
# The compact combine's scalar and F16C kernels promise the same bits: no FMA
# contraction (the AVX2 and AVX-512 kernels ask for FMA by intrinsics).
set_source_files_properties(src/compact_kernel.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
