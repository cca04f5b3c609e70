# The load test of relume-view's API (a CI test runs it, bounded: not a
# benchmark-only program, so it builds with the sanitizers too).
add_executable(relume-bench-view bench_view_main.cpp stream_bench.cpp)
target_link_libraries(relume-bench-view PRIVATE relume::view relume::player relume::cache_format fmt::fmt
  PkgConfig::HTTPLIB nlohmann_json::nlohmann_json relume_beast)
relume_set_warnings(relume-bench-view)
# Its socket client under the sanitizers: ASan alone and unoptimised (Beast's
# templates there cost 50 s of compile time at -O1 with UBSan); the server it
# drives, relume::view, keeps both sanitizers.
if(RELUME_SANITIZE)
  set_source_files_properties(stream_bench.cpp PROPERTIES COMPILE_OPTIONS "-O0;-fno-sanitize=undefined")
elseif(NOT RELUME_TSAN)
  # In Release at -O1 (25 s against 15 s of compile time): the client only
  # reads frames and stamps them; the server it measures keeps -O3.
  set_source_files_properties(stream_bench.cpp PROPERTIES COMPILE_OPTIONS -O1)
endif()
