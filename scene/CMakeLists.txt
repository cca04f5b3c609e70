# relume::scene — what precompute and player share: glTF scenes, cameras,
# lights, sampling, the Embree ray tracer and image files.
add_library(relume_scene
  src/animation.cpp
  src/camera.cpp
  src/emission.cpp
  src/cli.cpp
  src/gltf_loader.cpp
  src/gltf_writer.cpp
  src/image.cpp
  src/light.cpp
  src/light_json.cpp
  src/log.cpp
  src/parse.cpp
  src/progress.cpp
  src/ray_tracer.cpp
  src/scene_hash.cpp
  src/texture.cpp)
add_library(relume::scene ALIAS relume_scene)
target_include_directories(relume_scene PUBLIC include)
target_link_libraries(relume_scene
  PUBLIC glm::glm nlohmann_json::nlohmann_json
  PRIVATE embree xxHash::xxhash TinyGLTF::TinyGLTF PkgConfig::OIIO OpenEXR::OpenEXR Threads::Threads)
relume_set_warnings(relume_scene)
