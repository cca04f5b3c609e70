# relume::core — what every program needs and that is not the scene: command
# lines, logging, progress, errors, image files (EXR, PNG), output paths.
add_library(relume_core
  src/cli.cpp
  src/color.cpp
  src/frame_path.cpp
  src/image.cpp
  src/log.cpp
  src/memory.cpp
  src/parse.cpp
  src/progress.cpp
  src/write_queue.cpp)
add_library(relume::core ALIAS relume_core)
target_include_directories(relume_core PUBLIC include)
target_link_libraries(relume_core
  PUBLIC glm::glm
  PRIVATE PkgConfig::OIIO OpenEXR::OpenEXR fmt::fmt Threads::Threads)
relume_set_warnings(relume_core)
