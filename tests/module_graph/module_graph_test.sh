#!/usr/bin/env bash
# module_graph_test.sh SOURCE_DIR WORK: the module graph that CMake checks at
# configure time (cmake/RelumeModuleGraph.cmake) refuses an edge outside it.
# A probe project declares relume's libraries as empty targets and includes the
# project's own graph file:
#   1. with the graph's own edges only, configuration succeeds;
#   2. with each forbidden edge added (the player on the bake, cache_format on
#      anything of ours, an edge upward), configuration stops with the line
#      naming the library and the dependency.
set -u
src=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }

probe() {  # probe NAME EDGE_CMAKE: configures the probe with one extra edge
  local dir="$work/$1"
  mkdir -p "$dir"
  cat > "$dir/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.25)
project(relume_module_graph_probe NONE)
list(APPEND CMAKE_MODULE_PATH "$src/cmake")
include(RelumeModules)
foreach(lib IN LISTS RELUME_MODULES)
  add_library(relume_\${lib} INTERFACE)
  add_library(relume::\${lib} ALIAS relume_\${lib})
endforeach()
foreach(edge IN LISTS RELUME_MODULE_EDGES)
  string(REPLACE ">" ";" pair "\${edge}")
  list(GET pair 0 from)
  list(GET pair 1 to)
  target_link_libraries(relume_\${from} INTERFACE relume::\${to})
endforeach()
$2
relume_check_module_graph()
CMAKE
  cmake -S "$dir" -B "$dir/build" > "$dir/log" 2>&1
}

probe allowed "" || fail "the graph's own edges are refused: $(cat "$work/allowed/log")"
echo "the graph's own edges configure"
for edge in player:precompute cache_format:core estimator:player transport:precompute view:tools; do
  from=${edge%%:*} to=${edge##*:}
  if probe "$from-$to" "target_link_libraries(relume_$from INTERFACE relume::$to)"; then
    fail "relume_$from -> relume::$to was accepted"
  fi
  grep -q "relume: relume_$from must not depend on relume::$to" "$work/$from-$to/log" \
    || fail "relume_$from -> relume::$to: no line naming the edge: $(cat "$work/$from-$to/log")"
  echo "refused: relume_$from -> relume::$to"
done
