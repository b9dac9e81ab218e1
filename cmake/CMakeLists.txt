# Installs the prebuilt Rust library, its header, the CMake package files and a pkg-config
# file into a prefix:
#
#   cargo build --release --lib --no-default-features
#   cmake -S cmake -B build/package -DCMAKE_INSTALL_PREFIX=/usr/local
#   cmake --install build/package
#
# The shared library is installed as the usual versioned file and links:
#   lib/libspectralmark.so.<version>                        (the file; SONAME libspectralmark.so.<ABI major>)
#   lib/libspectralmark.so.<ABI major> -> libspectralmark.so.<version>   (what programs load)
#   lib/libspectralmark.so -> libspectralmark.so.<ABI major>             (what -lspectralmark finds)
# with <ABI major> from abi/SOVERSION (build.rs puts the same SONAME into the library). The
# release profile carries no debug info (Cargo.toml); `cargo build --profile release-debug`
# builds the same library with it.
#
# The library is taken from SPECTRALMARK_CARGO_TARGET_DIR/release (default: $CARGO_TARGET_DIR,
# else <repo>/target), so cargo stays the only build system of the Rust code.
cmake_minimum_required(VERSION 3.16)

get_filename_component(SPECTRALMARK_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/.." ABSOLUTE)
file(STRINGS "${SPECTRALMARK_ROOT}/Cargo.toml" _version_line REGEX "^version = \"[0-9.]+\"" LIMIT_COUNT 1)
string(REGEX REPLACE "^version = \"([0-9.]+)\"" "\\1" SPECTRALMARK_VERSION "${_version_line}")

project(SpectralMarkPackage VERSION ${SPECTRALMARK_VERSION} LANGUAGES C)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

if(DEFINED ENV{CARGO_TARGET_DIR})
  set(_default_target_dir "$ENV{CARGO_TARGET_DIR}")
else()
  set(_default_target_dir "${SPECTRALMARK_ROOT}/target")
endif()
set(SPECTRALMARK_CARGO_TARGET_DIR "${_default_target_dir}" CACHE PATH "cargo target directory holding release/libspectralmark.so")
set(_libdir "${SPECTRALMARK_CARGO_TARGET_DIR}/release")

foreach(_lib libspectralmark.so libspectralmark.a)
  if(NOT EXISTS "${_libdir}/${_lib}")
    message(FATAL_ERROR "${_libdir}/${_lib} not found: run `cargo build --release` first")
  endif()
endforeach()

file(STRINGS "${SPECTRALMARK_ROOT}/abi/SOVERSION" SPECTRALMARK_SOVERSION LIMIT_COUNT 1)
set(_real "libspectralmark.so.${SPECTRALMARK_VERSION}")
set(_soname "libspectralmark.so.${SPECTRALMARK_SOVERSION}")
# The library must carry the SONAME its links are named after (build.rs sets it).
execute_process(COMMAND readelf -d "${_libdir}/libspectralmark.so"
  OUTPUT_VARIABLE _dynamic RESULT_VARIABLE _readelf_status ERROR_QUIET)
if(_readelf_status EQUAL 0 AND NOT _dynamic MATCHES "Library soname: \\[${_soname}\\]")
  message(FATAL_ERROR "${_libdir}/libspectralmark.so has no SONAME ${_soname}: rebuild it with cargo")
endif()
install(FILES "${_libdir}/libspectralmark.so"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  RENAME "${_real}"
  PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
# The links, made here and installed as links.
file(MAKE_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}/links")
file(CREATE_LINK "${_real}" "${CMAKE_CURRENT_BINARY_DIR}/links/${_soname}" SYMBOLIC)
file(CREATE_LINK "${_soname}" "${CMAKE_CURRENT_BINARY_DIR}/links/libspectralmark.so" SYMBOLIC)
install(FILES
  "${CMAKE_CURRENT_BINARY_DIR}/links/${_soname}"
  "${CMAKE_CURRENT_BINARY_DIR}/links/libspectralmark.so"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${_libdir}/libspectralmark.a" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${SPECTRALMARK_ROOT}/include/spectralmark.h" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")

set(_config_dir "${CMAKE_INSTALL_LIBDIR}/cmake/SpectralMark")
configure_package_config_file(
  "${CMAKE_CURRENT_SOURCE_DIR}/SpectralMarkConfig.cmake.in"
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfig.cmake"
  INSTALL_DESTINATION "${_config_dir}"
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_LIBDIR)
# pkg-config: relocatable (paths relative to the .pc file's own directory).
file(RELATIVE_PATH _pc_to_prefix "/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/")
string(REGEX REPLACE "/$" "" _pc_to_prefix "${_pc_to_prefix}")
configure_file("${CMAKE_CURRENT_SOURCE_DIR}/spectralmark.pc.in"
  "${CMAKE_CURRENT_BINARY_DIR}/spectralmark.pc" @ONLY)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/spectralmark.pc"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
# 0.x releases break compatibility between minor versions.
write_basic_package_version_file(
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfigVersion.cmake"
  VERSION ${SPECTRALMARK_VERSION}
  COMPATIBILITY SameMinorVersion)
install(FILES
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfig.cmake"
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfigVersion.cmake"
  DESTINATION "${_config_dir}")
