relume_add_test_binary(relume_player_tests
  SOURCES box_cache.cpp compact_factor_test.cpp compact_test.cpp player_test.cpp progressive_test.cpp
    view_hostile_test.cpp view_test.cpp
  LIBS relume_test_support relume::player relume::precompute relume::scene relume::cache_format fmt::fmt
    PkgConfig::HTTPLIB PkgConfig::OIIO TBB::tbb)
# compact_factor_test.cpp tests the player's internal factoring (white box).
target_include_directories(relume_player_tests PRIVATE ${PROJECT_SOURCE_DIR}/player/src)
if(TARGET relume_player_avx2)
  target_link_libraries(relume_player_tests PRIVATE relume_player_avx2)
endif()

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

# relume-view's page in Debian's chromium, driven by puppeteer-core
# (tests/browser; scripts/install-deps.sh installs both): drag, place, exposure,
# layers, lights, alternatives, export and a recorded trajectory that
# relume-player plays.
find_program(RELUME_NODE node)
if(RELUME_NODE)
  add_test(NAME browser.view
    COMMAND ${RELUME_NODE} ${PROJECT_SOURCE_DIR}/tests/browser/view.test.mjs
      $<TARGET_FILE_DIR:relume-view> ${work}/cache ${work}/browser)
  set_tests_properties(browser.view PROPERTIES DEPENDS cli.player.build_cache LABELS browser
    TIMEOUT 300)
else()
  message(WARNING "relume: node not found; the browser test of relume-view is left out "
    "(scripts/install-deps.sh installs it)")
endif()

# relume-view from the command line: a bounded load test on loopback (8 clients,
# 3 s or 400 requests, whichever comes first; 0 errors or it fails), and
# one-line errors for what it cannot serve.
set(view $<TARGET_FILE:relume-view>)
add_test(NAME cli.view.load
  COMMAND $<TARGET_FILE:relume-bench-view> ${work}/cache --clients 8 --seconds 3 --max-requests 400 --threads 2)
set_tests_properties(cli.view.load PROPERTIES DEPENDS cli.player.build_cache LABELS cli
  PASS_REGULAR_EXPRESSION "\\| 8 \\| [0-9]+ \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\| 0 \\|")
function(relume_view_error name pattern)
  add_test(NAME cli.view.${name} COMMAND ${expect} "${pattern}" ${view} ${ARGN})
  set_tests_properties(cli.view.${name} PROPERTIES LABELS cli DEPENDS cli.player.build_cache)
endfunction()
relume_view_error(not_a_cache "not a relume cache|manifest" ${PROJECT_SOURCE_DIR}/tests --port 0)
relume_view_error(bad_port "--port: expected an integer in \\[0, 65535\\]" ${work}/cache --port 70000)
relume_view_error(bad_export_dir "--export-dir: is not a directory" ${work}/cache --port 0 --export-dir ${work}/no-such-dir)
relume_view_error(bad_bind "cannot listen on 203.0.113.7:0" ${work}/cache --port 0 --bind 203.0.113.7)
# relume-view --grow killed with kill -9 mid-growth: the cache verifies and
# plays; a new server finishes an interrupted layer, then grows where asked.
add_test(NAME cli.view.grow_kill
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/view_grow_kill_test.sh $<TARGET_FILE_DIR:relume-view>
          ${work}/cache ${work}/grow-kill)
set_tests_properties(cli.view.grow_kill PROPERTIES DEPENDS cli.player.build_cache LABELS cli TIMEOUT 300)
# relume-player --online: a trajectory frame whose light is poorly covered
# grows a copy of the cache (one layer, 16 trees) and is rendered again from it.
file(WRITE ${work}/online.json "{\"frames\": [{\"pos\": [1.0, 1.5, 1.0]}, {\"pos\": [1.32, 1.1, 1.35]}, {\"pos\": [1.0, 1.45, 1.0]}]}")
add_test(NAME cli.player.online_copy
  COMMAND sh -c "rm -rf '${work}/online-cache' && cp -r '${work}/cache' '${work}/online-cache'")
add_test(NAME cli.player.online
  COMMAND ${pl} ${work}/online-cache --online --online-trees 16 --trajectory ${work}/online.json
    -o ${work}/online/f_%02d.exr)
add_test(NAME cli.player.online_verify COMMAND $<TARGET_FILE:relume-inspect> ${work}/online-cache verify)
set_tests_properties(cli.player.online_copy PROPERTIES DEPENDS cli.player.build_cache LABELS cli
  FIXTURES_SETUP online_cache)
set_tests_properties(cli.player.online PROPERTIES DEPENDS cli.player.online_copy LABELS cli
  FIXTURES_REQUIRED online_cache
  PASS_REGULAR_EXPRESSION "frame 2: grew the cache by 16 trees at 1 position\\(s\\) in [0-9.]+ s \\(coverage of light 1: [0-9.]+ % before, 100.0 % now; 40 trees in all\\)")
set_tests_properties(cli.player.online_verify PROPERTIES DEPENDS cli.player.online LABELS cli
  PASS_REGULAR_EXPRESSION "intact")
relume_player_error(online_no_reuse "--online: cannot be combined with --no-reuse" ${work}/cache -o ${work}/x_%d.exr --online --no-reuse)
relume_player_error(online_flag_alone "--online-trees: only applies with --online" ${work}/cache -o ${work}/x_%d.exr --online-trees 4)
# relume-player --online --window: the paper's sliding window (window 1 = no reuse).
add_test(NAME cli.player.window
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/window_test.sh $<TARGET_FILE_DIR:relume-player> ${work}/cache ${work}/window)
set_tests_properties(cli.player.window PROPERTIES DEPENDS cli.player.build_cache LABELS cli TIMEOUT 300)
