relume_add_test_binary(relume_tools_tests
  SOURCES reference_test.cpp inspect_test.cpp compare_test.cpp semantic_fuzz_test.cpp plot_test.cpp
  LIBS relume_test_support relume::tools relume::scene relume::precompute relume::player relume::cache_format nlohmann_json::nlohmann_json
    fmt::fmt)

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
    "no-camera|cameras"
    "accessor-offset-wraps|accessor 0 \\(POSITION.*byteOffset 18446744073709551608 is beyond"
    "accessor-count-2p32|accessor 0 \\(POSITION.*count 4294967297 - 1"
    "accessor-count-negative|accessor 0: count must be a non-negative integer"
    "accessors-not-array|accessors: must be an array, but is a string"
    "buffer-bytelength-mismatch|buffer 0: byteLength is 99999999999, but its data: URI holds 36"
    "position-unsigned-byte|accessor 0 \\(POSITION.*must be FLOAT VEC3, but is UNSIGNED_BYTE"
    "position-vec2|must be FLOAT VEC3, but is FLOAT VEC2"
    "spot-zero-scale|node 2 'Lamp'.*zero scale"
    "light-zero-matrix|node 2 'Lamp': matrix's last row"
    "node-float-overflow|node 2 'Lamp': translation element 0 \\(1e\\+300\\) is beyond"
    "camera-animation-output-count|accessor 2 \\(output of animation 0 'Fly' channel 0\\): has 1 values, expected 2 for 2 keys"
    "bufferview-minus-one|accessor 0: bufferView must be an index \\(a non-negative integer\\), but is -1"
    "mesh-index-wraps|node 0: mesh 4294967296 is out of range \\(the file has 1 meshes\\)"
    "scene-index-wraps|scene: scene 4294967296 is out of range \\(the file has 1 scenes\\)"
    "translation-not-array|node 2: translation must be an array of 3 numbers, but is a string \\(x\\)"
    "light-type-unknown|KHR_lights_punctual light 0: type must be \"directional\", \"point\" or \"spot\", but is a string \\(x\\)"
    "mode-not-integer|mesh 0 primitive 0: mode must be an integer in \\[0, 6\\], but is a string \\(x\\)"
    "basecolor-two-numbers|material 0 pbrMetallicRoughness: baseColorFactor must be an array of 4 numbers, but is an array of 2")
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

# relume-inspect and relume-compare on a cache built by relume-precompute.
set(inspect $<TARGET_FILE:relume-inspect>)
set(compare $<TARGET_FILE:relume-compare>)
set(icache ${out}/inspect-cache)
add_test(NAME cli.inspect.build_cache
  COMMAND $<TARGET_FILE:relume-precompute> ${RELUME_DEFAULT_SCENE} -o ${icache} --resolution 48x48
    --trees-per-key 2 --quiet --force --no-sync)
function(relume_inspect_test name)
  add_test(NAME cli.inspect.${name} COMMAND ${ARGN})
  set_tests_properties(cli.inspect.${name} PROPERTIES LABELS cli DEPENDS cli.inspect.build_cache)
endfunction()
relume_inspect_test(info ${inspect} ${icache} info)
set_tests_properties(cli.inspect.info PROPERTIES PASS_REGULAR_EXPRESSION "trees +48 .*complete")
relume_inspect_test(verify_intact ${inspect} ${icache} verify)
set_tests_properties(cli.inspect.verify_intact PROPERTIES PASS_REGULAR_EXPRESSION "intact: every checksum")
relume_inspect_test(trees ${inspect} ${icache} trees --sort energy --limit 4)
relume_inspect_test(thumbs ${inspect} ${icache} thumbs -o ${out}/inspect/sheet.png --size 32)
relume_inspect_test(coverage_grid ${inspect} ${icache} coverage --grid -o ${out}/inspect/coverage.vdb
  --voxels 8 --probes 32)
relume_inspect_test(export_vdb ${inspect} ${icache} export-vdb -o ${out}/inspect/firsthits.vdb)
# A flipped byte inside the second chunk: verify fails with one line naming
# the segment, the tile and the tree.
relume_inspect_test(corrupt ${CMAKE_CURRENT_SOURCE_DIR}/corrupt_copy.sh ${icache} ${out}/inspect-broken
  segment-000000.rlb 8292)
relume_inspect_test(verify_corrupt ${expect}
  "^relume-inspect: error: .*segment-000000\\.rlb: tile [0-9]+ tree [0-9]+ .*chunk checksum mismatch"
  ${inspect} ${out}/inspect-broken verify)
set_tests_properties(cli.inspect.verify_corrupt PROPERTIES DEPENDS cli.inspect.corrupt)
relume_inspect_test(not_a_cache ${expect} "not a relume cache|manifest" ${inspect} ${PROJECT_SOURCE_DIR}/tests verify)
relume_inspect_test(unknown_command ${expect} "frobnicate: unknown command" ${inspect} ${icache} frobnicate)
relume_inspect_test(coverage_needs_mode ${expect} "coverage: give --at" ${inspect} ${icache} coverage)
# The OpenVDB tools read both files (vdb_print comes with libopenvdb-tools).
find_program(RELUME_VDB_PRINT vdb_print)
if(RELUME_VDB_PRINT)
  relume_inspect_test(vdb_print_coverage ${RELUME_VDB_PRINT} -l ${out}/inspect/coverage.vdb)
  set_tests_properties(cli.inspect.vdb_print_coverage PROPERTIES DEPENDS cli.inspect.coverage_grid
    PASS_REGULAR_EXPRESSION "Name: coverage")
  relume_inspect_test(vdb_print_firsthits ${RELUME_VDB_PRINT} -l ${out}/inspect/firsthits.vdb)
  set_tests_properties(cli.inspect.vdb_print_firsthits PROPERTIES DEPENDS cli.inspect.export_vdb
    PASS_REGULAR_EXPRESSION "Name: firsthits")
endif()

# relume-compare on the reference frames rendered above: a sequence against
# itself has no error and no flicker; bad inputs give one line.
add_test(NAME cli.compare.sequence_with_itself
  COMMAND ${compare} ${out}/frame_%04d.exr ${out}/frame_%04d.exr)
set_tests_properties(cli.compare.sequence_with_itself PROPERTIES LABELS cli
  DEPENDS cli.reference_default_scene_frames
  PASS_REGULAR_EXPRESSION "\\| combined \\| 0\\.000000e\\+00 \\| 0\\.000000e\\+00 \\| 0\\.000000e\\+00 \\| 0\\.000000e\\+00 \\|")
relume_cli_error(compare.missing_file "missing\\.exr: file: cannot open" ${compare} ${out}/frame_0001.exr ${out}/missing.exr)
relume_cli_error(compare.no_frames "nothing_%04d\\.exr: no frames" ${compare} ${out}/nothing_%04d.exr ${out}/frame_%04d.exr)
relume_cli_error(compare.mixed "give two frame patterns or two images" ${compare} ${out}/frame_%04d.exr ${out}/frame_0001.exr)
set_tests_properties(cli.compare.missing_file cli.compare.no_frames cli.compare.mixed PROPERTIES
  DEPENDS cli.reference_default_scene_frames)
relume_inspect_test(no_command ${expect} "arguments: expected CACHE COMMAND" ${inspect} ${icache})

# The evaluation report end to end, at toy size (the real reports are in docs/evaluation).
add_test(NAME cli.evaluate_writes_a_report
  COMMAND $<TARGET_FILE:relume-evaluate> ${RELUME_DEFAULT_SCENE} -o ${CMAKE_CURRENT_BINARY_DIR}/eval
    --resolution 16x16 --frames 4 --reference-trees 2 --seeds 2 --no-path-tracer --parts A,B,C)
# Part D at toy size: its table, and its references kept for the next run.
add_test(NAME cli.evaluate_equal_time
  COMMAND $<TARGET_FILE:relume-evaluate> ${RELUME_DEFAULT_SCENE} -o ${CMAKE_CURRENT_BINARY_DIR}/eval-d
    --parts D --d-resolution 16x16 --d-frames 1,24 --reference-spp 64 --tracer-spp 4,16)
set_tests_properties(cli.evaluate_equal_time PROPERTIES LABELS cli)
add_test(NAME cli.evaluate_equal_time_report
  COMMAND ${CMAKE_COMMAND} -E cat ${CMAKE_CURRENT_BINARY_DIR}/eval-d/equal-time.md
    ${CMAKE_CURRENT_BINARY_DIR}/eval-d/references/cornell-box-16x16-spp64-seed1-frame0024.exr)
set_tests_properties(cli.evaluate_equal_time_report PROPERTIES DEPENDS cli.evaluate_equal_time
  PASS_REGULAR_EXPRESSION "path tracer 16 spp.*\\| 24 \\| \\*\\*[0-9.e-]+\\*\\* \\|")
relume_cli_error(evaluate.bad_parts "--parts: expected letters among A,B,C,D, got 'E'" $<TARGET_FILE:relume-evaluate> ${RELUME_DEFAULT_SCENE} -o ${CMAKE_CURRENT_BINARY_DIR}/eval-x --parts E)
relume_cli_error(evaluate.bad_frame "--d-frames: frame 99 is not among the animation's 24" $<TARGET_FILE:relume-evaluate> ${RELUME_DEFAULT_SCENE} -o ${CMAKE_CURRENT_BINARY_DIR}/eval-x --parts D --d-resolution 8x8 --d-frames 99)
add_test(NAME cli.evaluate_report_exists
  COMMAND ${CMAKE_COMMAND} -E cat ${CMAKE_CURRENT_BINARY_DIR}/eval/report.md ${CMAKE_CURRENT_BINARY_DIR}/eval/rmse-per-frame.svg
    ${CMAKE_CURRENT_BINARY_DIR}/eval/flicker-per-frame.svg)
set_tests_properties(cli.evaluate_report_exists PROPERTIES DEPENDS cli.evaluate_writes_a_report
  PASS_REGULAR_EXPRESSION "## B\\. 4 frames at equal precompute time")
set_tests_properties(cli.evaluate_writes_a_report PROPERTIES LABELS cli)

# The sweeps' check for NaN and Inf in EXRs (tests/tools/exr_finite.sh), with
# the sweeps in the Release build alone.
if(NOT RELUME_SANITIZE)
  add_test(NAME cli.exr_finite
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/exr_finite_test.sh ${out}/exr-finite)
  set_tests_properties(cli.exr_finite PROPERTIES LABELS cli TIMEOUT 120)
endif()

# Hostile values for every numeric flag of every program: exit status < 3 and one error line.
# Release build only: its ~300 process starts would take ~25 minutes under ASan, and what
# they check (exit status, message shape) is the same there.
if(NOT RELUME_SANITIZE)
  foreach(program precompute reference player inspect compact)
    add_test(NAME cli.fuzz_flags.${program}
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_fuzz.sh ${program} ${PROJECT_BINARY_DIR}/bin
        ${RELUME_DEFAULT_SCENE} ${out}/cli-fuzz-${program})
    set_tests_properties(cli.fuzz_flags.${program} PROPERTIES LABELS cli TIMEOUT 600 COST 10)
  endforeach()
endif()

# tools/slurm/relume-bake on a one-node Slurm cluster (scripts/slurm-local.sh):
# 4 shards baked and merged play exactly like one build; a cancelled task
# resubmitted; no cluster. Needs root and the Slurm packages (else skipped).
# Release build only: it checks the script and the cluster, not memory errors
# (precompute.shards_merge_to_one_build runs the merge under the sanitizers).
if(NOT RELUME_SANITIZE)
  add_test(NAME cli.slurm_bake
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_bake_test.sh ${PROJECT_BINARY_DIR}/bin
      ${RELUME_DEFAULT_SCENE} ${out}/slurm-bake)
  # COST (here and at the other long cases: seconds, roughly): ctest starts the
  # costliest first; on a fresh build tree it has no timings of its own yet,
  # and a long case started last makes the pass wait for it alone.
  set_tests_properties(cli.slurm_bake PROPERTIES LABELS cli TIMEOUT 600 SKIP_RETURN_CODE 77 COST 50)
endif()

# relume-compact end to end: the compact part is built, reported by inspect,
# used by the player by default and not with --exact; a damaged one is named
# by verify and refused by the player, one line each.
set(ccache ${out}/compact-cache)
add_test(NAME cli.compact.build_cache
  COMMAND $<TARGET_FILE:relume-precompute> ${RELUME_DEFAULT_SCENE} -o ${ccache} --resolution 48x48
    --trees-per-key 4 --quiet --force --no-sync)
function(relume_compact_test name)
  add_test(NAME cli.compact.${name} COMMAND ${ARGN})
  set_tests_properties(cli.compact.${name} PROPERTIES LABELS cli DEPENDS cli.compact.build)
endfunction()
add_test(NAME cli.compact.build COMMAND $<TARGET_FILE:relume-compact> ${ccache} --check-frames 2)
set_tests_properties(cli.compact.build PROPERTIES LABELS cli DEPENDS cli.compact.build_cache
  PASS_REGULAR_EXPRESSION "residual per tile at most 0\\.00[0-9]+ of the tile's norm \\(tolerance 0\\.01\\)")
relume_compact_test(info ${inspect} ${ccache} info)
set_tests_properties(cli.compact.info PROPERTIES
  PASS_REGULAR_EXPRESSION "compact +compact\\.rlc, [0-9.]+ MiB = 1/[0-9.]+ of the RGBE; tolerance 0\\.01 per tile")
relume_compact_test(verify ${inspect} ${ccache} verify)
set_tests_properties(cli.compact.verify PROPERTIES PASS_REGULAR_EXPRESSION "intact: every checksum")
relume_compact_test(plays_it $<TARGET_FILE:relume-player> ${ccache} -o ${out}/compact.exr
  --light "pos=1,1.5,1")
set_tests_properties(cli.compact.plays_it PROPERTIES PASS_REGULAR_EXPRESSION "playing the compact part")
relume_compact_test(exact $<TARGET_FILE:relume-player> ${ccache} -o ${out}/compact-exact.exr
  --light "pos=1,1.5,1" --exact)
set_tests_properties(cli.compact.exact PROPERTIES FAIL_REGULAR_EXPRESSION "compact part")
relume_compact_test(corrupt ${CMAKE_CURRENT_SOURCE_DIR}/corrupt_copy.sh ${ccache} ${out}/compact-broken
  compact.rlc 3000)
relume_compact_test(verify_corrupt ${expect}
  "^relume-inspect: error: .*compact\\.rlc: tile 0 \\(byte [0-9]+\\): checksum is"
  ${inspect} ${out}/compact-broken verify)
relume_compact_test(player_corrupt ${expect}
  "^relume-player: error: .*compact\\.rlc: tile 0 \\(byte [0-9]+\\): checksum is"
  $<TARGET_FILE:relume-player> ${out}/compact-broken -o ${out}/x.exr --light "pos=1,1.5,1")
set_tests_properties(cli.compact.verify_corrupt cli.compact.player_corrupt PROPERTIES
  DEPENDS cli.compact.corrupt)
relume_compact_test(bad_tolerance ${expect} "--tolerance: expected a number in \\[0\\.002, 0\\.5\\], got 0\\.9"
  $<TARGET_FILE:relume-compact> ${ccache} --tolerance 0.9)
relume_compact_test(not_a_cache ${expect} "not a relume cache|manifest"
  $<TARGET_FILE:relume-compact> ${PROJECT_SOURCE_DIR}/tests)
