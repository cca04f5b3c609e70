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
  PRIVATE TBB::tbb fmt::fmt PkgConfig::HTTPLIB Boost::headers PkgConfig::TURBOJPEG)
target_include_directories(relume_view PRIVATE src)
relume_set_warnings(relume_view)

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
