# The bake's library: the output directory's life, the append contract, the
# dry-run model, the quality presets.
relume_add_test_binary(relume_precompute_tests
  SOURCES bake_test.cpp
  LIBS relume_test_support relume::precompute relume::scene fmt::fmt)

set(pre $<TARGET_FILE:relume-precompute>)
set(expect ${PROJECT_SOURCE_DIR}/tests/tools/expect_error.sh)
set(valid ${PROJECT_SOURCE_DIR}/tests/data/valid-triangle.gltf)
set(work ${CMAKE_CURRENT_BINARY_DIR}/cli-work)
file(MAKE_DIRECTORY ${work})

add_test(NAME precompute.resume_after_kill_is_bit_identical
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/resume_test.sh ${pre} ${RELUME_DEFAULT_SCENE} ${work}/resume)
set_tests_properties(precompute.resume_after_kill_is_bit_identical PROPERTIES LABELS cli TIMEOUT 300)
# --append: a cache grown by a layer of new keys plays exactly like one build of
# all the keys; an append killed with kill -9 verifies and resumes; refusals.
add_test(NAME precompute.append_equals_one_build
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/append_test.sh $<TARGET_FILE_DIR:relume-precompute>
          ${RELUME_DEFAULT_SCENE} ${work}/append)
set_tests_properties(precompute.append_equals_one_build PROPERTIES LABELS cli TIMEOUT 300 COST 6)
# --shard I/N + relume-merge: merged shards play exactly like one build; a
# killed shard resumes; a merged cache grows by --append; refusals.
add_test(NAME precompute.shards_merge_to_one_build
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/shard_test.sh $<TARGET_FILE_DIR:relume-precompute>
          ${RELUME_DEFAULT_SCENE} ${work}/shards)
set_tests_properties(precompute.shards_merge_to_one_build PROPERTIES LABELS cli TIMEOUT 300 COST 13)
# --surface: a surface cache grown by --append and one merged from shards play
# exactly like one build; what --surface refuses.
add_test(NAME precompute.surface_grows_and_shards_like_one_build
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/surface_test.sh $<TARGET_FILE_DIR:relume-precompute>
          ${RELUME_DEFAULT_SCENE} ${work}/surface)
set_tests_properties(precompute.surface_grows_and_shards_like_one_build PROPERTIES LABELS cli TIMEOUT 300 COST 6)
# relume's own kernels: a bake and a playback on the scalar paths (RELUME_SIMD=scalar)
# are the same bytes and frames as on this CPU's best.
add_test(NAME precompute.simd_paths_agree_bit_for_bit
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/simd_paths_test.sh $<TARGET_FILE_DIR:relume-precompute>
          ${RELUME_DEFAULT_SCENE} ${work}/simd-paths)
set_tests_properties(precompute.simd_paths_agree_bit_for_bit PROPERTIES LABELS cli TIMEOUT 300)
# RELUME_SIMD and RELUME_EMBREE_ISA with a value that is not a choice: one line, exit 2 / 1.
add_test(NAME cli.precompute.simd_unknown
  COMMAND ${CMAKE_COMMAND} -E env RELUME_SIMD=avx9 ${expect}
          "RELUME_SIMD=avx9: expected one of native, avx2, scalar" ${pre} ${valid} -o ${work}/x --quiet)
add_test(NAME cli.precompute.embree_isa_unknown
  COMMAND ${CMAKE_COMMAND} -E env RELUME_EMBREE_ISA=avx3 ${expect}
          "RELUME_EMBREE_ISA=avx3: expected one of native, sse2, sse4.2, avx, avx2, avx512" ${pre} ${valid} -o ${work}/x --quiet --force)
set_tests_properties(cli.precompute.simd_unknown cli.precompute.embree_isa_unknown PROPERTIES LABELS cli)
# Caches never stuck: a killed first commit, two writers, a full disk (tmpfs; skipped without mount).
foreach(case first-commit first-commit-kill two-writers enospc)
  add_test(NAME precompute.stuck_cache.${case}
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/stuck_cache_test.sh ${pre} $<TARGET_FILE:relume-inspect>
            ${RELUME_DEFAULT_SCENE} ${work}/stuck-${case} ${case})
  set_tests_properties(precompute.stuck_cache.${case} PROPERTIES LABELS cli TIMEOUT 300 SKIP_RETURN_CODE 77)
endforeach()
set_tests_properties(precompute.stuck_cache.first-commit-kill PROPERTIES COST 15)

function(relume_precompute_error name pattern)
  add_test(NAME cli.precompute.${name} COMMAND ${expect} "${pattern}" ${pre} ${ARGN})
  set_tests_properties(cli.precompute.${name} PROPERTIES LABELS cli)
endfunction()
relume_precompute_error(split_zero "--split: expected an integer in \\[1," ${valid} -o ${work}/x --split 0)
relume_precompute_error(spp_huge "--spp: expected an integer in \\[1, 1024\\]" ${valid} -o ${work}/x --spp 100000)
relume_precompute_error(resolution "--resolution: expected WxH" ${valid} -o ${work}/x --resolution 300)
relume_precompute_error(clamp_negative "--clamp: must be >= 0" ${valid} -o ${work}/x --clamp -1)
relume_precompute_error(discontinuity "--discontinuity: N must divide" ${valid} -o ${work}/x --discontinuity 3)
relume_precompute_error(keys_without_box "--keys: only applies with --keys-box" ${valid} -o ${work}/x --keys 5)
relume_precompute_error(box_without_keys "--keys: --keys-box needs --keys N" ${valid} -o ${work}/x --keys-box 0,0,0,1,1,1)
relume_precompute_error(box_inverted "--keys-box: expected x0,y0,z0,x1,y1,z1 with x0 <= x1" ${valid} -o ${work}/x --keys-box 1,0,0,0,1,1 --keys 4)
relume_precompute_error(missing_scene "missing\\.gltf: file: cannot open" ${work}/missing.gltf -o ${work}/x)
relume_precompute_error(no_output "-o: a cache directory is required" ${valid})
relume_precompute_error(albedo_range "--albedo: each channel must be in \\[0, 1\\]" ${valid} -o ${work}/x --albedo -1,0,0)
relume_precompute_error(quality_unknown "--quality: expected preview or final, got 'best'" ${valid} -o ${work}/x --quality best)
relume_precompute_error(compensation_without_clamp "--compensation: compensates the clamp: it needs a clamp distance above 0" ${valid} -o ${work}/x --compensation 4 --clamp 0)
relume_precompute_error(compensation_range "--compensation: expected an integer in \\[0, 64\\]" ${valid} -o ${work}/x --compensation 65)
relume_precompute_error(quality_with_append "--quality: an append keeps the cache's own settings" ${valid} -o ${work}/x --append --quality final)
relume_precompute_error(resume_nothing "--resume: there is no cache to resume" ${valid} -o ${work}/never-built --resume)
relume_precompute_error(not_a_cache "exists and is not a relume cache" ${valid} -o ${CMAKE_CURRENT_SOURCE_DIR} --resolution 8x8)
# Tree counts a cache cannot hold, and builds that would not fit in memory, refused before
# anything is allocated or written.
relume_precompute_error(trees_beyond_cache "--trees-per-key: 1000 keys × 1000000 trees per key = 1000000000 trees; a cache holds at most 268435456" ${valid} -o ${work}/x --keys-box 0,0,0,1,1,1 --keys 1000 --trees-per-key 1000000)
relume_precompute_error(trees_beyond_memory "--trees-per-key: 1000 keys × 100000 trees per key = 100000000 trees at 300x300 \\(tiles in flight [0-9.]+ TiB.* would need [0-9.]+ TiB; this machine has" ${valid} -o ${work}/x --keys-box 0,0,0,1,1,1 --keys 1000 --trees-per-key 100000 --threads 2)
relume_precompute_error(keys_beyond_memory "--keys: 1000000 keys × 1 trees per key = 1000000 trees at 300x300 \\(tiles in flight [0-9.]+ TiB.* would need" ${valid} -o ${work}/x --keys-box 0,0,0,1,1,1 --keys 1000000 --threads 64)
# A complete cache is never overwritten without --force.
add_test(NAME cli.precompute.build_small
  COMMAND ${pre} ${valid} -o ${work}/complete --resolution 40x30 --trees-per-key 4 --quiet --force)
relume_precompute_error(refuses_overwrite "a complete cache already exists; use --force" ${valid} -o ${work}/complete --resolution 40x30 --trees-per-key 4 --quiet)
set_tests_properties(cli.precompute.refuses_overwrite PROPERTIES DEPENDS cli.precompute.build_small)
relume_precompute_error(other_settings_cannot_resume "use --force" ${valid} -o ${work}/complete --resolution 40x30 --trees-per-key 5 --quiet)
set_tests_properties(cli.precompute.other_settings_cannot_resume PROPERTIES DEPENDS cli.precompute.build_small)

# Keys from a JSON list, and a dry run that writes nothing.
file(WRITE ${work}/keys.json "{\"keys\": [{\"pos\": [0.3, 0.3, 1]}, {\"pos\": [0.2, 0.2, 0.8], \"intensity\": 2, \"spot\": [0, 0, -1, 10, 30]}]}")
add_test(NAME cli.precompute.keys_json
  COMMAND ${pre} ${valid} -o ${work}/json-keys --keys-json ${work}/keys.json --resolution 32x32 --quiet --force)
set_tests_properties(cli.precompute.keys_json PROPERTIES LABELS cli)
add_test(NAME cli.precompute.dry_run COMMAND ${pre} ${valid} --dry-run --resolution 64x48)
set_tests_properties(cli.precompute.dry_run PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "dry run \\(nothing written\\).*rays: shooting.*cache: .*memory: .*budget.*time: gathering")
file(WRITE ${work}/bad-keys.json "{\"keys\": [{\"pos\": [0, 0]}]}")
relume_precompute_error(bad_keys_json "bad-keys\\.json: keys\\[0\\]\\.pos: expected 3 numbers" ${valid} -o ${work}/x --keys-json ${work}/bad-keys.json)
# A misspelt field is refused, not ignored ("colour" gave a white key), and a
# key list's size is checked before it is read (a sparse 300 MiB file).
file(WRITE ${work}/colour-keys.json "{\"keys\": [{\"pos\": [0.3, 0.3, 1], \"colour\": [1, 0, 0]}]}")
relume_precompute_error(keys_json_unknown_field
  "colour-keys\\.json: keys\\[0\\]: unknown field 'colour' \\(known: pos, color, intensity, spot\\)"
  ${valid} -o ${work}/x --keys-json ${work}/colour-keys.json)
add_test(NAME cli.precompute.keys_json_too_large
  COMMAND sh -c "truncate -s 300M \"$1\" && exec \"$2\" \"$3\" \"$4\" \"$5\" -o \"$6\" --keys-json \"$1\""
    sh ${work}/huge-keys.json ${expect} "huge-keys\\.json: file: 300\\.0 MiB of JSON, more than the 256\\.0 MiB"
    ${pre} ${valid} ${work}/x)
set_tests_properties(cli.precompute.keys_json_too_large PROPERTIES LABELS cli)
