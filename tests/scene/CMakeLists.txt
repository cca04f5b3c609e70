relume_add_test_binary(relume_scene_tests
  SOURCES
    animation_test.cpp
    cli_test.cpp
    gltf_test.cpp
    image_test.cpp
    light_test.cpp
    ray_tracer_test.cpp
    sampling_test.cpp
    texture_test.cpp
    test_support.cpp
  LIBS relume::scene TinyGLTF::TinyGLTF OpenEXR::OpenEXR PkgConfig::OIIO nlohmann_json::nlohmann_json)
target_include_directories(relume_scene_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
