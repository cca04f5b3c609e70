# relume::transport — a scene and keys to tree images in memory, with no cache
# directory in sight: choosing keys, shooting light-path trees, their mixture
# denominators D(s), the G-buffer, the compensation chains and tile-major
# gathering through Embree. The bake (relume::precompute) writes its tiles to
# a cache; a long-lived process may link it to shoot and gather on its own.
add_library(relume_transport
  src/gather.cpp
  src/keys.cpp
  src/surface.cpp
  src/transport.cpp
  src/trees.cpp)
add_library(relume::transport ALIAS relume_transport)
target_include_directories(relume_transport PUBLIC include)
target_link_libraries(relume_transport
  PUBLIC relume::estimator relume::cache_format
  PRIVATE TBB::tbb nlohmann_json::nlohmann_json fmt::fmt)
relume_set_warnings(relume_transport)
# The gather kernel's sqrt must vectorise (it never sees negative input).
set_source_files_properties(src/gather.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
