# relume::player — playback of a cache for any lights. Depends on the estimator
# (hence scene and cache_format), never on precompute.
add_library(relume_player
  src/append_process.cpp
  src/compact_build.cpp
  src/compact_factor.cpp
  src/compact_kernel.cpp
  src/compact_main.cpp
  src/http_front.cpp
  src/player.cpp
  src/player_main.cpp
  src/trajectory.cpp
  src/view_main.cpp
  src/view_server.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp)
add_library(relume::player ALIAS relume_player)
target_include_directories(relume_player PUBLIC include)
target_link_libraries(relume_player PUBLIC relume::estimator PRIVATE TBB::tbb fmt::fmt Eigen3::Eigen
  PkgConfig::HTTPLIB)
target_include_directories(relume_player PRIVATE src)

# relume-view's page: player/web's files, embedded into the library as bytes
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
relume_set_warnings(relume_player)
# The compact kernels' scalar and AVX paths promise the same bits: no FMA contraction.
set_source_files_properties(src/compact_kernel.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)

add_executable(relume-player cmd/relume-player.cpp)
target_link_libraries(relume-player PRIVATE relume::player)
relume_set_warnings(relume-player)

# relume-compact's factoring again, compiled for AVX2 + FMA (Eigen chooses its
# kernels at compile time: twice as fast here). A shared library of its own,
# every symbol hidden and bound locally (-Bsymbolic), so that its code runs
# only through factorImageMatrixAvx2, which the player calls where the CPU
# has AVX2 and FMA. The sanitizer build leaves it out (the same source is
# checked there in its portable build, and Eigen under ASan costs minutes).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND NOT RELUME_SANITIZE AND NOT RELUME_TSAN)
  add_library(relume_player_avx2 SHARED src/compact_factor.cpp)
  target_compile_definitions(relume_player_avx2 PRIVATE RELUME_FACTOR_FUNCTION=factorImageMatrixAvx2)
  target_compile_options(relume_player_avx2 PRIVATE -mavx2 -mfma -fvisibility=hidden
    -fvisibility-inlines-hidden)
  target_link_options(relume_player_avx2 PRIVATE -Wl,-Bsymbolic
    -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/src/player_avx2.map)
  set_target_properties(relume_player_avx2 PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/player_avx2.map)
  target_include_directories(relume_player_avx2 PRIVATE src)
  target_link_libraries(relume_player_avx2 PRIVATE relume::estimator Eigen3::Eigen)
  relume_set_warnings(relume_player_avx2)
  target_link_libraries(relume_player PRIVATE relume_player_avx2)
  target_compile_definitions(relume_player PRIVATE RELUME_HAVE_COMPACT_AVX2)
endif()

add_executable(relume-view cmd/relume-view.cpp)
target_link_libraries(relume-view PRIVATE relume::player)
relume_set_warnings(relume-view)

add_executable(relume-compact cmd/relume-compact.cpp)
target_link_libraries(relume-compact PRIVATE relume::player)
relume_set_warnings(relume-compact)

# Under the sanitizers, Eigen's templates with full debug information make
# these files take minutes each: line tables only (-g1).
if(RELUME_SANITIZE)
  set_source_files_properties(src/compact_factor.cpp src/compact_build.cpp PROPERTIES
    COMPILE_OPTIONS -g1)
endif()
