relume_add_test_binary(relume_live_tests
  SOURCES error_estimate_test.cpp growth_test.cpp window_bias_test.cpp
  LIBS relume_test_support relume_box_cache_support relume::live relume::player relume::precompute
    relume::transport relume::scene
    relume::cache_format fmt::fmt TBB::tbb)

# The cache the player's command-line tests build (tests/player).
set(work ${RELUME_CLI_WORK})
set(expect ${RELUME_EXPECT_ERROR})
set(pl $<TARGET_FILE:relume-player>)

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
# kill -9 of relume-player --online while it writes behind its frames.
add_test(NAME cli.player.online_kill
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/online_kill_test.sh $<TARGET_FILE_DIR:relume-player> ${work}/cache ${work}/online-kill)
set_tests_properties(cli.player.online_kill PROPERTIES DEPENDS cli.player.build_cache LABELS cli TIMEOUT 300)
