# relume::estimator — the reuse estimator's math in one place
# (docs/estimator.md): g_z(s), the mixture denominator D(s), balance-heuristic
# and no-reuse weights, coverage, the record conversions, build settings.
# Above scene and cache_format, below precompute and player.
add_library(relume_estimator
  src/build_settings.cpp
  src/compensation.cpp
  src/estimator.cpp
  src/records.cpp)
add_library(relume::estimator ALIAS relume_estimator)
target_include_directories(relume_estimator PUBLIC include)
target_link_libraries(relume_estimator
  PUBLIC relume::scene relume::cache_format
  PRIVATE TBB::tbb nlohmann_json::nlohmann_json)
relume_set_warnings(relume_estimator)
