relume_add_test_binary(relume_view_tests
  SOURCES view_hostile_test.cpp view_stream_test.cpp view_surface_test.cpp view_test.cpp
  LIBS relume_test_support relume_box_cache_support relume::view relume::player relume::precompute
    relume::scene
    relume::cache_format fmt::fmt PkgConfig::HTTPLIB TBB::tbb relume_beast)

# The cache the player's command-line tests build (tests/player).
set(work ${RELUME_CLI_WORK})
set(expect ${RELUME_EXPECT_ERROR})
set(pl $<TARGET_FILE:relume-player>)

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
    TIMEOUT 300 COST 12)
  # The frame stream as a user sees it, on the README's cache (built here from
  # the bundled scene): a CDP drag at 60 moves/s; frames arrive, JPEG while
  # moving, PNG when still, the final pass shown; latency and frames/s printed.
  add_test(NAME browser.stream
    COMMAND ${RELUME_NODE} ${PROJECT_SOURCE_DIR}/tests/browser/stream.test.mjs
      $<TARGET_FILE_DIR:relume-view> ${work}/readme-cache ${work}/stream
      --build ${RELUME_DEFAULT_SCENE} --rate 60 --seconds 2)
  set_tests_properties(browser.stream PROPERTIES LABELS browser TIMEOUT 300 COST 20)
  # A surface cache's page: orbit, pan, dolly and walk the camera, place a
  # light from the moved camera, export the lightmap EXR and the lit glb, and
  # a recorded walk that relume-player plays.
  add_test(NAME browser.surface
    COMMAND ${RELUME_NODE} ${PROJECT_SOURCE_DIR}/tests/browser/surface.test.mjs
      $<TARGET_FILE_DIR:relume-view> ${work}/surface ${work}/browser-surface)
  set_tests_properties(browser.surface PROPERTIES DEPENDS cli.player.build_surface_cache
    LABELS browser TIMEOUT 300 COST 10)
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
# The frame stream without a browser: 60 states/s for 1 s on one socket, every
# state's frame received, the last one's final pass (figures printed, not checked).
add_test(NAME cli.view.stream_load
  COMMAND $<TARGET_FILE:relume-bench-view> ${work}/cache --stream --seconds 1 --rate 60 --threads 2)
set_tests_properties(cli.view.stream_load PROPERTIES DEPENDS cli.player.build_cache LABELS cli
  PASS_REGULAR_EXPRESSION "\\| 60 \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\| [0-9.]+ \\+ [0-9.]+ \\| [0-9]+ \\| [0-9.]+ \\| [0-9.]+ \\|")
add_test(NAME cli.view.bench_rate_without_stream
  COMMAND ${expect} "--rate: only applies with --stream" $<TARGET_FILE:relume-bench-view>
    ${work}/cache --rate 30)
set_tests_properties(cli.view.bench_rate_without_stream PROPERTIES LABELS cli
  DEPENDS cli.player.build_cache)
function(relume_view_error name pattern)
  add_test(NAME cli.view.${name} COMMAND ${expect} "${pattern}" ${view} ${ARGN})
  set_tests_properties(cli.view.${name} PROPERTIES LABELS cli DEPENDS cli.player.build_cache)
endfunction()
relume_view_error(not_a_cache "not a relume cache|manifest" ${PROJECT_SOURCE_DIR}/tests --port 0)
relume_view_error(bad_port "--port: expected an integer in \\[0, 65535\\]" ${work}/cache --port 70000)
relume_view_error(bad_export_dir "--export-dir: is not a directory" ${work}/cache --port 0 --export-dir ${work}/no-such-dir)
relume_view_error(bad_bind "cannot listen on 203.0.113.7:0" ${work}/cache --port 0 --bind 203.0.113.7)
relume_view_error(window_without_grow "--window: only applies with --grow" ${work}/cache --port 0 --window 8)
relume_view_error(converge_without_grow "--converge-trees: only applies with --grow" ${work}/cache --port 0 --converge-trees 8)
relume_view_error(bad_window "--window: expected an integer in \\[1, 1048576\\]" ${work}/cache --port 0 --grow --window 0)
relume_view_error(bad_moving_budget "--moving-budget: expected a number in \\[0, 1e\\+06\\], got -1" ${work}/cache --port 0 --moving-budget -1)
relume_view_error(nan_moving_budget "--moving-budget: expected a finite number, got 'nan'" ${work}/cache --port 0 --moving-budget nan)
# A surface cache: relume-view moves its camera, grows it not (relume-precompute
# --append does); a screen cache refuses the flags of any camera.
relume_view_error(surface_refuses_grow
  "surface: --grow: is a surface cache \\(relume-precompute --surface\\): online growth gathers screen images"
  ${work}/surface --port 0 --grow)
relume_view_error(screen_refuses_resolution
  "--resolution: .*cache is a screen cache: it plays the camera and image it was built for"
  ${work}/cache --port 0 --resolution 64x36)
relume_view_error(bad_surface_spp "--spp: expected an integer in \\[1, 64\\]" ${work}/surface --port 0 --spp 0)
set_tests_properties(cli.view.surface_refuses_grow cli.view.bad_surface_spp PROPERTIES
  DEPENDS "cli.player.build_surface_cache")
# relume-view --grow killed with kill -9 mid-growth: the cache verifies and
# plays; a new server finishes an interrupted layer, then grows where asked.
add_test(NAME cli.view.grow_kill
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/view_grow_kill_test.sh $<TARGET_FILE_DIR:relume-view>
          ${work}/cache ${work}/grow-kill)
set_tests_properties(cli.view.grow_kill PROPERTIES DEPENDS cli.player.build_cache LABELS cli TIMEOUT 300 COST 8)
