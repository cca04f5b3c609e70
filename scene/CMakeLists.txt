# relume::scene — the static scene that precompute and player share: glTF
# loading and writing, cameras, lights, animation, sampling, the Embree ray
# tracer (the only code that sees Embree).
add_library(relume_scene
  src/animation.cpp
  src/atlas.cpp
  src/camera.cpp
  src/emission.cpp
  src/gbuffer.cpp
  src/gltf_accessors.cpp
  src/gltf_json_shape.cpp
  src/gltf_loader.cpp
  src/gltf_text.cpp
  src/gltf_writer.cpp
  src/light.cpp
  src/light_json.cpp
  src/lightmap.cpp
  src/lit_glb.cpp
  src/limits.cpp
  src/ray_tracer.cpp
  src/scene.cpp
  src/scene_hash.cpp
  src/scene_options.cpp
  src/texture.cpp)
add_library(relume::scene ALIAS relume_scene)
target_include_directories(relume_scene PUBLIC include)
target_link_libraries(relume_scene
  PUBLIC relume::core glm::glm nlohmann_json::nlohmann_json
  PRIVATE embree xxHash::xxhash TinyGLTF::TinyGLTF Threads::Threads fmt::fmt)
relume_set_warnings(relume_scene)
if(RELUME_CHECK_RAYS)
  target_compile_definitions(relume_scene PRIVATE RELUME_CHECK_RAYS)
endif()
