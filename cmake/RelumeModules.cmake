# relume_allow_dependencies(TARGET [relume::LIB ...]): stops configuration
# when TARGET links any of our libraries (relume::*, relume_*) that is not
# listed, so the module graph in the top-level CMakeLists.txt cannot drift.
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
          "see the module graph in CMakeLists.txt")
      endif()
    endforeach()
  endforeach()
endfunction()
