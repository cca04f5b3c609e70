# Finds every third-party dependency. Each comes from a Debian 12 package;
# when one is missing, configuration stops with the package to install
# (scripts/install-deps.sh installs them all).

macro(relume_require found debian_package what)
  if(NOT ${found})
    message(FATAL_ERROR
      "relume: ${what} not found. Install the Debian package '${debian_package}' "
      "(or run scripts/install-deps.sh, which installs every dependency).")
  endif()
endmacro()

find_package(Threads REQUIRED)

find_package(embree 3 QUIET)
relume_require(embree_FOUND libembree-dev "Embree 3")

find_package(OpenEXR QUIET)
relume_require(OpenEXR_FOUND libopenexr-dev "OpenEXR")

# OpenImageIO's CMake config names /usr/include/opencv4, which does not exist
# without OpenCV's headers; its pkg-config file is correct, so use that.
find_package(PkgConfig QUIET)
relume_require(PKG_CONFIG_FOUND pkg-config "pkg-config")
pkg_check_modules(OIIO QUIET IMPORTED_TARGET OpenImageIO)
relume_require(OIIO_FOUND libopenimageio-dev "OpenImageIO")

find_package(glm QUIET)
relume_require(glm_FOUND libglm-dev "GLM")

find_package(TinyGLTF QUIET)
relume_require(TinyGLTF_FOUND libtinygltf-dev "tinygltf")

find_package(nlohmann_json 3 QUIET)
relume_require(nlohmann_json_FOUND nlohmann-json3-dev "nlohmann JSON")

find_package(TBB QUIET)
relume_require(TBB_FOUND libtbb-dev "oneTBB")

find_path(XXHASH_INCLUDE_DIR xxhash.h)
find_library(XXHASH_LIBRARY xxhash)
if(XXHASH_INCLUDE_DIR AND XXHASH_LIBRARY)
  set(XXHASH_FOUND TRUE)
  add_library(relume_xxhash INTERFACE)
  target_include_directories(relume_xxhash SYSTEM INTERFACE ${XXHASH_INCLUDE_DIR})
  target_link_libraries(relume_xxhash INTERFACE ${XXHASH_LIBRARY})
  add_library(xxHash::xxhash ALIAS relume_xxhash)
endif()
relume_require(XXHASH_FOUND libxxhash-dev "xxHash")

find_package(fmt QUIET)
relume_require(fmt_FOUND libfmt-dev "fmt")

# Eigen: the linear algebra of the compact playback representation.
find_package(Eigen3 3.3 QUIET NO_MODULE)
relume_require(Eigen3_FOUND libeigen3-dev "Eigen")

# cpp-httplib (relume-view): Debian builds it as a shared library with
# OpenSSL, zlib and Brotli support; its pkg-config file carries the matching
# CPPHTTPLIB_* definitions, which every user must see (they change the ABI).
pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
relume_require(HTTPLIB_FOUND libcpp-httplib-dev "cpp-httplib")

# relume-view's frame stream: WebSocket through Boost.Beast (header-only, with
# Boost.Asio and the header-only Boost.System), moving frames as JPEG through
# libjpeg-turbo's TurboJPEG API.
find_package(Boost 1.74 QUIET CONFIG COMPONENTS headers)
relume_require(Boost_FOUND libboost-dev "Boost (Beast, Asio)")
# Asio fences its handlers with std::atomic_thread_fence, which GCC's
# ThreadSanitizer does not model (-Wtsan, an error under RELUME_WERROR); the
# hand-offs between threads go through the scheduler's mutex, which it sees.
if(RELUME_TSAN AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_property(TARGET Boost::headers APPEND PROPERTY INTERFACE_COMPILE_OPTIONS -Wno-tsan)
endif()
pkg_check_modules(TURBOJPEG QUIET IMPORTED_TARGET libturbojpeg)
relume_require(TURBOJPEG_FOUND libturbojpeg0-dev "libjpeg-turbo (TurboJPEG)")

# OpenVDB ships only a find module, outside CMake's default path, and that
# module needs Boost iostreams headers that libopenvdb-dev does not pull in.
if(EXISTS /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
  list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
endif()
find_package(OpenVDB QUIET)
relume_require(OpenVDB_FOUND "libopenvdb-dev libboost-iostreams-dev" "OpenVDB")

if(RELUME_BUILD_TESTS)
  find_package(GTest QUIET)
  relume_require(GTest_FOUND libgtest-dev "GoogleTest")
endif()
