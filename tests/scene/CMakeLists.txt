relume_add_test_binary(relume_scene_tests
  SOURCES
    animation_test.cpp
    atlas_test.cpp
    camera_animation_test.cpp
    gltf_test.cpp
    light_test.cpp
    lightmap_test.cpp
    ray_tracer_test.cpp
    spec_test.cpp
    sampling_test.cpp
    texture_test.cpp
  LIBS relume::scene relume_test_support TinyGLTF::TinyGLTF OpenEXR::OpenEXR nlohmann_json::nlohmann_json)
target_include_directories(relume_scene_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(RELUME_CHECK_RAYS)
  target_compile_definitions(relume_scene_tests PRIVATE RELUME_CHECK_RAYS)
endif()
