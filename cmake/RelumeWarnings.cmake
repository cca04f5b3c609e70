# relume_set_warnings(target): the project's warning set, applied to our own
# targets only (never to third-party headers, which come in as SYSTEM).
function(relume_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
    -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual
    -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  if(RELUME_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
