# relume::core — what every program needs and that is not the scene: command
# lines, logging, progress, errors, image files (EXR, PNG), output paths.
add_library(relume_core
  src/cli.cpp
  src/color.cpp
  src/cpu.cpp
  src/file.cpp
  src/frame_path.cpp
  src/image.cpp
  src/log.cpp
  src/oiio_loader.cpp
  src/memory.cpp
  src/parse.cpp
  src/progress.cpp
  src/simd.cpp
  src/write_queue.cpp)
add_library(relume::core ALIAS relume_core)
target_include_directories(relume_core PUBLIC include)
target_link_libraries(relume_core
  PUBLIC glm::glm
  PRIVATE OpenEXR::OpenEXR fmt::fmt Threads::Threads ${CMAKE_DL_LIBS})
relume_set_warnings(relume_core)

# OpenImageIO in a module of its own, beside librelume_core.so, loaded on the
# first PNG or texture: linked into every program, Debian's OpenImageIO and
# its ~250 libraries cost each process start ~0.4 s of CPU (src/oiio_module.h).
add_library(relume_oiio MODULE src/oiio_module.cpp)
target_include_directories(relume_oiio PRIVATE include)
target_link_libraries(relume_oiio PRIVATE PkgConfig::OIIO glm::glm)
set_target_properties(relume_oiio PROPERTIES CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
relume_set_warnings(relume_oiio)
add_dependencies(relume_core relume_oiio)
