# relume_allow_dependencies(TARGET [relume::LIB ...]): stops configuration
# when TARGET links any of our libraries (relume::*, relume_*) that is not
# listed, so the module graph (RELUME_MODULE_EDGES, below) cannot drift.
# Only direct dependencies are checked: with every library checked, that
# fixes the whole graph.
function(relume_allow_dependencies target)
  set(allowed ${ARGN})
  foreach(property LINK_LIBRARIES INTERFACE_LINK_LIBRARIES)
    get_target_property(libs ${target} ${property})
    if(NOT libs)
      continue()
    endif()
    foreach(lib IN LISTS libs)
      # $<LINK_ONLY:x> wraps PRIVATE dependencies of static libraries.
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" lib "${lib}")
      string(REGEX REPLACE "^relume_" "relume::" lib "${lib}")
      if(lib MATCHES "^relume::" AND NOT lib IN_LIST allowed)
        message(FATAL_ERROR
          "relume: ${target} must not depend on ${lib} (allowed: ${allowed}); "
          "see the module graph in cmake/RelumeModules.cmake")
      endif()
    endforeach()
  endforeach()
endfunction()

# The module graph: relume's libraries (relume_NAME, alias relume::NAME) and
# the direct dependencies each may have, as FROM>TO edges (FROM links TO).
# Every arrow points down the layers of README.md's layout table; the top-level
# CMakeLists.txt calls relume_check_module_graph() once every library exists,
# and tests/module_graph shows it refusing an edge outside this list.
set(RELUME_MODULES core beast cache_format scene estimator transport precompute player compact_avx2
  compact_avx512 compact live view tools)
set(RELUME_MODULE_EDGES
  scene>core
  estimator>scene estimator>cache_format
  transport>estimator transport>cache_format
  precompute>transport precompute>estimator
  player>estimator
  compact_avx2>estimator compact_avx512>estimator compact>player compact>compact_avx2
  compact>compact_avx512
  live>player live>transport
  view>player view>live view>beast
  tools>player tools>precompute tools>estimator tools>scene tools>cache_format tools>core)

# relume_check_module_graph(): relume_allow_dependencies for every library of
# RELUME_MODULES that exists (relume_compact_avx2 and relume_compact_avx512
# are left out of sanitizer builds), with the edges above as its allowed list.
function(relume_check_module_graph)
  foreach(module IN LISTS RELUME_MODULES)
    if(NOT TARGET relume_${module})
      continue()
    endif()
    set(allowed)
    foreach(edge IN LISTS RELUME_MODULE_EDGES)
      string(REPLACE ">" ";" pair "${edge}")
      list(GET pair 0 from)
      list(GET pair 1 to)
      if(from STREQUAL module)
        list(APPEND allowed relume::${to})
      endif()
    endforeach()
    relume_allow_dependencies(relume_${module} ${allowed})
  endforeach()
endfunction()
