relume_add_test_binary(relume_tools_tests
  SOURCES reference_test.cpp ../scene/test_support.cpp
  LIBS relume::tools relume::scene)

# Command-line behaviour of the programs: bad scenes and absurd flags give one
# line naming the file (or flag) and the element, and a non-zero exit.
set(ref $<TARGET_FILE:relume-reference>)
set(expect ${CMAKE_CURRENT_SOURCE_DIR}/expect_error.sh)
set(bad ${PROJECT_SOURCE_DIR}/tests/data/bad-scenes)
set(valid ${PROJECT_SOURCE_DIR}/tests/data/valid-triangle.gltf)
set(out ${CMAKE_CURRENT_BINARY_DIR}/cli-out)
file(MAKE_DIRECTORY ${out})

function(relume_cli_error name pattern)
  add_test(NAME cli.${name} COMMAND ${expect} "${pattern}" ${ARGN})
  set_tests_properties(cli.${name} PROPERTIES LABELS cli)
endfunction()

foreach(case
    "malformed-json|JSON"
    "accessor-out-of-range|accessor 0 \\(POSITION"
    "bufferview-out-of-range|bufferView 0"
    "index-out-of-range|accessor 1 \\(indices"
    "unsupported-required-extension|extensionsRequired"
    "no-triangles|meshes: the scene has no triangles"
    "nan-position|not finite \\(nan\\)"
    "infinite-position|not finite \\(inf\\)"
    "lines-mode|mode LINES"
    "node-cycle|cycle"
    "no-light|KHR_lights_punctual"
    "no-camera|cameras")
  string(REPLACE "|" ";" parts "${case}")
  list(GET parts 0 file)
  list(GET parts 1 pattern)
  relume_cli_error(bad_scene.${file} "^relume-reference: error: .*${file}\\.gltf: .*${pattern}"
    ${ref} ${bad}/${file}.gltf -o ${out}/x.exr --spp 1 --resolution 4x4 --quiet)
endforeach()
relume_cli_error(bad_scene.missing_file "missing\\.gltf: file: cannot open"
  ${ref} ${bad}/missing.gltf -o ${out}/x.exr)
relume_cli_error(flag.spp_zero "--spp: expected an integer in \\[1," ${ref} ${valid} -o ${out}/x.exr --spp 0)
relume_cli_error(flag.spp_text "--spp: expected an integer" ${ref} ${valid} -o ${out}/x.exr --spp many)
relume_cli_error(flag.resolution "--resolution: expected an integer in \\[1," ${ref} ${valid} -o ${out}/x.exr --resolution 0x10)
relume_cli_error(flag.frame_past_end "--frame: expected an integer in \\[1, 1\\]" ${ref} ${valid} -o ${out}/x.exr --frame 2)
relume_cli_error(flag.unknown "--sp: unknown option" ${ref} ${valid} -o ${out}/x.exr --sp 4)
relume_cli_error(flag.no_output "-o: an output file is required" ${ref} ${valid})
relume_cli_error(flag.bad_light "--light pos: expected 3 comma-separated numbers" ${ref} ${valid} -o ${out}/x.exr --light "pos=1,2")
relume_cli_error(flag.bad_camera "--camera fov" ${ref} ${valid} -o ${out}/x.exr --camera "eye=0,0,3 target=0,0,0 fov=200")
relume_cli_error(flag.albedo_range "--albedo: each channel must be in \\[0, 1\\]" ${ref} ${valid} -o ${out}/x.exr --albedo 2,0,0)
relume_cli_error(flag.unknown_light_name "no light named 'Sun'" ${ref} ${valid} -o ${out}/x.exr --light Sun)
relume_cli_error(output.unwritable_directory "cannot create the output directory" ${ref} ${valid} -o /proc/relume/x.exr)
relume_cli_error(output.frames_need_pattern "-o: several frames need a pattern"
  ${ref} ${RELUME_DEFAULT_SCENE} -o ${out}/x.exr --frames 1:2)

# The main job's path works end to end on the bundled scene: frames as EXR + PNG.
add_test(NAME cli.reference_default_scene_frames
  COMMAND ${ref} ${RELUME_DEFAULT_SCENE} --frames 1:2 --spp 2 --resolution 32x32 -o ${out}/frame_%04d.exr --png --quiet)
add_test(NAME cli.reference_default_scene_frames_exist
  COMMAND ${CMAKE_COMMAND} -E cat ${out}/frame_0001.exr ${out}/frame_0002.png)
set_tests_properties(cli.reference_default_scene_frames_exist PROPERTIES
  DEPENDS cli.reference_default_scene_frames LABELS cli)
set_tests_properties(cli.reference_default_scene_frames PROPERTIES LABELS cli)
