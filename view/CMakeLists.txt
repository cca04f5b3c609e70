# Boost.Asio and Boost.Beast (relume-view's frame stream, its test's and
# relume-bench-view's socket clients) with their non-template code compiled
# once, here; every user links this target instead of Boost::headers.
add_library(relume_beast STATIC src/beast_compiled.cpp)
set_target_properties(relume_beast PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_definitions(relume_beast PUBLIC BOOST_ASIO_SEPARATE_COMPILATION
  BOOST_BEAST_SEPARATE_COMPILATION)
target_link_libraries(relume_beast PUBLIC Boost::headers Threads::Threads)
# Boost's own code: ASan alone under the sanitizers (25 s with UBSan, as much
# as the stream's server itself).
if(RELUME_SANITIZE)
  target_compile_options(relume_beast PRIVATE -fno-sanitize=undefined)
endif()

# relume::view — relume-view's HTTP server over one CachePlayer, its
# connection front and its page. cpp-httplib is used here alone.
add_library(relume_view
  src/frame_stream.cpp
  src/http_front.cpp
  src/view_main.cpp
  src/view_server.cpp
  src/view_stream.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp)
add_library(relume::view ALIAS relume_view)
target_include_directories(relume_view PUBLIC include)
target_link_libraries(relume_view PUBLIC relume::player relume::live
  PRIVATE TBB::tbb fmt::fmt PkgConfig::HTTPLIB relume_beast PkgConfig::TURBOJPEG)
target_include_directories(relume_view PRIVATE src)
relume_set_warnings(relume_view)
# The stream's socket code: Beast's templates cost 34 s of compile time at -O3
# against 17 s at -O1 (the optimiser is half of it), and nothing in it is
# arithmetic: the frames are rendered, tone-mapped and encoded elsewhere.
# Under the sanitizers it gets ASan alone (70 s of compile time with UBSan):
# the stream's messages are parsed in view_stream.cpp, which keeps both.
if(RELUME_SANITIZE)
  set_source_files_properties(src/frame_stream.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=undefined)
elseif(NOT RELUME_TSAN)
  set_source_files_properties(src/frame_stream.cpp PROPERTIES COMPILE_OPTIONS -O1)
endif()

# relume-view's page: view/web's files, embedded into the library as bytes
# (cmake/EmbedFiles.cmake), so that the program needs nothing beside itself.
set(RELUME_VIEW_WEB_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/web/index.html
  ${CMAKE_CURRENT_SOURCE_DIR}/web/view.css
  ${CMAKE_CURRENT_SOURCE_DIR}/web/view.js)
string(REPLACE ";" "|" RELUME_VIEW_WEB_LIST "${RELUME_VIEW_WEB_FILES}")
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp
    -DNAMESPACE=relume::view -DFILES=${RELUME_VIEW_WEB_LIST}
    -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  DEPENDS ${RELUME_VIEW_WEB_FILES} ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  COMMENT "Embedding relume-view's page" VERBATIM)

add_executable(relume-view cmd/relume-view.cpp)
target_link_libraries(relume-view PRIVATE relume::view)
relume_set_warnings(relume-view)
