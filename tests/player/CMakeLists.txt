# The bundled box scene's small cache (box_cache.h), which the player's,
# compact's, live's and view's tests build in their temporary directories.
add_library(relume_box_cache_support STATIC box_cache.cpp)
target_include_directories(relume_box_cache_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(relume_box_cache_support PUBLIC relume_test_support relume::player
  PRIVATE relume::precompute relume::scene)
target_compile_definitions(relume_box_cache_support PRIVATE RELUME_BINARY_DIR="${PROJECT_BINARY_DIR}")
relume_set_warnings(relume_box_cache_support)

# player_test.cpp and progressive_test.cpp also run relume-player's main
# (relume/live/player_main.h) in-process.
# compact_kernel_test.cpp tests the compact combine's kernels (white box) and
# builds a compact part (relume::compact) for the player's frames.
# surface_reference_test.cpp compares a surface cache's frames with the
# reference path tracer (relume::tools).
relume_add_test_binary(relume_player_tests
  SOURCES compact_kernel_test.cpp direct_test.cpp playback_test.cpp player_test.cpp
    progressive_test.cpp surface_camera_test.cpp surface_reference_test.cpp surface_test.cpp
    trajectory_test.cpp visibility_raster_test.cpp
  LIBS relume_test_support relume_box_cache_support relume::player relume::live relume::precompute
    relume::compact relume::scene relume::cache_format relume::tools fmt::fmt TBB::tbb)
target_include_directories(relume_player_tests PRIVATE ${PROJECT_SOURCE_DIR}/player/src)

# Command-line behaviour: a light outside the keys' region warns; a bad cache
# or scene gives one line and a non-zero exit.
set(pl $<TARGET_FILE:relume-player>)
set(pre $<TARGET_FILE:relume-precompute>)
set(expect ${PROJECT_SOURCE_DIR}/tests/tools/expect_error.sh)
set(work ${CMAKE_CURRENT_BINARY_DIR}/cli-work)
file(MAKE_DIRECTORY ${work})
add_test(NAME cli.player.build_cache
  COMMAND ${pre} ${RELUME_DEFAULT_SCENE} -o ${work}/cache --resolution 64x64 --quiet --force --no-sync)
add_test(NAME cli.player.plays_the_keys
  COMMAND ${pl} ${work}/cache -o ${work}/frames/f_%04d.exr --png --quiet)
add_test(NAME cli.player.uncovered_light_warns
  COMMAND ${pl} ${work}/cache -o ${work}/hidden.exr --light "pos=1.32,1.1,1.35")
set_tests_properties(cli.player.uncovered_light_warns PROPERTIES PASS_REGULAR_EXPRESSION "% coverage: part of its light falls where no key")
file(WRITE ${work}/path.csv "x,y,z,r,g,b,intensity\n1,1.5,1,1,1,1,1\n1.2,1.5,1,1,0.5,0.5,2\n")
add_test(NAME cli.player.trajectory_csv
  COMMAND ${pl} ${work}/cache -o ${work}/traj/f_%04d.exr --trajectory ${work}/path.csv --quiet)
function(relume_player_error name pattern)
  add_test(NAME cli.player.${name} COMMAND ${expect} "${pattern}" ${pl} ${ARGN})
  set_tests_properties(cli.player.${name} PROPERTIES LABELS cli DEPENDS cli.player.build_cache)
endfunction()
relume_player_error(not_a_cache "not a relume cache|manifest" ${PROJECT_SOURCE_DIR}/tests -o ${work}/x.exr)
relume_player_error(other_scene "built for another scene" ${work}/cache --scene ${PROJECT_SOURCE_DIR}/tests/data/valid-triangle.gltf -o ${work}/x.exr)
relume_player_error(no_reuse_with_light "--no-reuse: only applies" ${work}/cache -o ${work}/x.exr --no-reuse --light "pos=1,1,1")
relume_player_error(bad_layers "--layers: unknown layer 'ambient'" ${work}/cache -o ${work}/x.exr --layers direct,ambient)
relume_player_error(frames_pattern "-o: several frames need a pattern" ${work}/cache -o ${work}/x.exr)
file(WRITE ${work}/bad.csv "1,2\n")
relume_player_error(bad_trajectory "bad\\.csv: line 1: expected 3" ${work}/cache -o ${work}/x.exr --trajectory ${work}/bad.csv)
# Trajectory files are read as strictly as flags: decimal numbers (0x10 was
# read as 16), no unknown field, and a size checked before the file is read
# (a sparse file of 300 MiB: no disk, and nothing of it read).
file(WRITE ${work}/hex.csv "0x10,1.5,1\n")
relume_player_error(trajectory_hex "hex\\.csv: line 1: field 1: expected a finite number, got '0x10'"
  ${work}/cache -o ${work}/x.exr --trajectory ${work}/hex.csv)
file(WRITE ${work}/colour.json "{\"frames\": [{\"pos\": [1, 1.5, 1], \"colour\": [1, 0, 0]}]}")
relume_player_error(trajectory_unknown_field
  "colour\\.json: frames\\[0\\]: unknown field 'colour' \\(known: pos, color, intensity, spot\\)"
  ${work}/cache -o ${work}/x.exr --trajectory ${work}/colour.json)
add_test(NAME cli.player.trajectory_too_large
  COMMAND sh -c "truncate -s 300M \"$1\" && exec \"$2\" \"$3\" \"$4\" \"$5\" -o \"$6\" --trajectory \"$1\""
    sh ${work}/huge.json ${expect} "huge\\.json: file: 300\\.0 MiB of JSON, more than the 256\\.0 MiB"
    ${pl} ${work}/cache ${work}/t_%04d.exr)
set_tests_properties(cli.player.trajectory_too_large PROPERTIES LABELS cli DEPENDS cli.player.build_cache)
set_tests_properties(cli.player.plays_the_keys cli.player.uncovered_light_warns cli.player.trajectory_csv PROPERTIES
  DEPENDS cli.player.build_cache LABELS cli)
# Another trajectory: the light animation of a glTF file (the bundled scene's own).
add_test(NAME cli.player.trajectory_gltf
  COMMAND ${pl} ${work}/cache -o ${work}/traj-gltf/f_%04d.exr --trajectory ${RELUME_DEFAULT_SCENE} --frames 1:3 --quiet)
set_tests_properties(cli.player.trajectory_gltf PROPERTIES DEPENDS cli.player.build_cache LABELS cli)
file(WRITE ${work}/path.json "{\"frames\": [{\"pos\": [1, 1.5, 1], \"spot\": [0, -1, 0, 20, 40]}, {\"pos\": [1.1, 1.5, 1], \"intensity\": 3}]}")
add_test(NAME cli.player.trajectory_json
  COMMAND ${pl} ${work}/cache -o ${work}/traj-json/f_%04d.exr --trajectory ${work}/path.json --quiet)
set_tests_properties(cli.player.trajectory_json PROPERTIES DEPENDS cli.player.build_cache LABELS cli)
# The progressive combine under a time budget: the first pass is always shown,
# and the weight fraction read is reported.
add_test(NAME cli.player.budget
  COMMAND ${pl} ${work}/cache -o ${work}/budget.exr --light "pos=1,1.5,1" --budget-ms 0.001)
set_tests_properties(cli.player.budget PROPERTIES DEPENDS cli.player.build_cache LABELS cli
  PASS_REGULAR_EXPRESSION "progressive, budget 0.001 ms per frame: read [0-9.]+ % of the weight mass")
relume_player_error(bad_budget "--budget-ms: expected a number in \\[0.001, 3.6e\\+06\\], got 0" ${work}/cache -o ${work}/x.exr --budget-ms 0)
relume_player_error(budget_no_reuse "--budget-ms: the progressive combine does not apply" ${work}/cache -o ${work}/x_%d.exr --no-reuse --budget-ms 5)

# A surface cache plays any camera (relume-view's: tests/view).
add_test(NAME cli.player.build_surface_cache
  COMMAND ${pre} ${RELUME_DEFAULT_SCENE} -o ${work}/surface --surface --texel-size 0.08 --quiet --force --no-sync)
set_tests_properties(cli.player.build_surface_cache PROPERTIES LABELS cli)
add_test(NAME cli.player.surface_any_camera
  COMMAND ${pl} ${work}/surface -o ${work}/surface-f.exr --frames 1:1 --quiet --resolution 64x36
    --camera "eye=1.7,1.2,0.3 target=0.4,0.6,1.6 fov=60")
set_tests_properties(cli.player.surface_any_camera
  PROPERTIES LABELS cli DEPENDS cli.player.build_surface_cache)

# The cache and the helpers the view's and live's command-line tests use.
set(RELUME_CLI_WORK ${work} PARENT_SCOPE)
set(RELUME_EXPECT_ERROR ${expect} PARENT_SCOPE)
