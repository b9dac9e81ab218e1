# The MeshLab filter plugin libfilter_spectralmark.so, built out of MeshLab's tree against an
# installed MeshLab: its shared library libmeshlab-common.so (shipped in Debian's binary
# package `meshlab`) and the plugin headers (src/common) and vcglib of the same version's
# source (Debian: `apt-get source meshlab`; .ci/setup fetches it into target/meshlab-src, the
# plugin headers and vcglib only). Only the plugin is
# compiled, nothing of MeshLab itself.
#
#   cmake -S plugins/meshlab -B build/meshlab \
#         -DMESHLAB_SOURCE_DIR=/path/to/meshlab-2020.09+dfsg1 \
#         -DCMAKE_PREFIX_PATH=/prefix/of/the/spectralmark/cmake/package
#   cmake --build build/meshlab
#   cmake --install build/meshlab        # into MESHLAB_PLUGIN_DIR (MeshLab's plugins folder)
#
# spectralmark is linked statically (SpectralMark::spectralmark_static) so that the plugin is
# the one file MeshLab loads, with nothing to find at run time; its Rust symbols are kept
# private to the plugin (--exclude-libs).
cmake_minimum_required(VERSION 3.16)
project(FilterSpectralMark LANGUAGES CXX)

set(MESHLAB_SOURCE_DIR "" CACHE PATH "MeshLab source tree of the installed version (holds src/common and vcglib)")
set(MESHLAB_LIB_DIR "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/meshlab" CACHE PATH "folder of the installed libmeshlab-common.so")
set(MESHLAB_PLUGIN_DIR "${MESHLAB_LIB_DIR}/plugins" CACHE PATH "where MeshLab loads plugins from (install destination)")

if(NOT EXISTS "${MESHLAB_SOURCE_DIR}/src/common/interfaces.h")
  message(FATAL_ERROR "MESHLAB_SOURCE_DIR=${MESHLAB_SOURCE_DIR} has no src/common/interfaces.h: point it at MeshLab's source of the installed version")
endif()
find_library(MESHLAB_COMMON meshlab-common PATHS "${MESHLAB_LIB_DIR}" NO_DEFAULT_PATH REQUIRED)
# vcglib: bundled beside src/ in MeshLab's release tarballs.
if(EXISTS "${MESHLAB_SOURCE_DIR}/vcglib/vcg")
  set(VCGLIB_DIR "${MESHLAB_SOURCE_DIR}/vcglib")
else()
  set(VCGLIB_DIR "${MESHLAB_SOURCE_DIR}/src/vcglib")
endif()
file(READ "${MESHLAB_SOURCE_DIR}/ML_VERSION" MESHLAB_VERSION)
string(STRIP "${MESHLAB_VERSION}" MESHLAB_VERSION)
message(STATUS "MeshLab ${MESHLAB_VERSION}: headers ${MESHLAB_SOURCE_DIR}/src/common, ${MESHLAB_COMMON}")

# MeshLab 2020.09 is C++14 (Debian builds it with -std=gnu++14).
set(CMAKE_CXX_STANDARD 14)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_AUTOMOC ON)
find_package(Qt5 REQUIRED COMPONENTS Core Gui Widgets OpenGL Xml)
find_package(GLEW REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(SpectralMark 0.1 REQUIRED)

add_library(filter_spectralmark MODULE filter_spectralmark.cpp filter_spectralmark.h)
target_include_directories(filter_spectralmark PRIVATE
  "${MESHLAB_SOURCE_DIR}/src" "${VCGLIB_DIR}")
# MESHLAB_SCALAR must be the one libmeshlab-common.so was built with (float: CMeshO's layout).
target_compile_definitions(filter_spectralmark PRIVATE MESHLAB_SCALAR=float)
target_link_libraries(filter_spectralmark PRIVATE
  "${MESHLAB_COMMON}" Qt5::Core Qt5::Gui Qt5::Widgets Qt5::OpenGL Qt5::Xml GLEW::GLEW Eigen3::Eigen
  SpectralMark::spectralmark_static)
target_link_options(filter_spectralmark PRIVATE "LINKER:--exclude-libs,ALL" "LINKER:--no-undefined")
# MeshLab's plugins find libmeshlab-common.so beside their folder (as Debian's own do).
set_target_properties(filter_spectralmark PROPERTIES
  PREFIX "lib" INSTALL_RPATH "${MESHLAB_LIB_DIR}" BUILD_RPATH "${MESHLAB_LIB_DIR}")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(filter_spectralmark PRIVATE -Wall -Wno-unknown-pragmas -Wno-deprecated-declarations -Wno-deprecated-copy -Wno-class-memaccess)
endif()

install(TARGETS filter_spectralmark LIBRARY DESTINATION "${MESHLAB_PLUGIN_DIR}")
