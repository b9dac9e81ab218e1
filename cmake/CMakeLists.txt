# Installs the prebuilt Rust library, its header and the CMake package files into a prefix:
#
#   cargo build --release --lib --no-default-features
#   cmake -S cmake -B build/package -DCMAKE_INSTALL_PREFIX=/usr/local
#   cmake --install build/package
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

install(FILES "${_libdir}/libspectralmark.so"
  DESTINATION "${CMAKE_INSTALL_LIBDIR}"
  PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
install(FILES "${_libdir}/libspectralmark.a" DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(FILES "${SPECTRALMARK_ROOT}/include/spectralmark.h" DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")

set(_config_dir "${CMAKE_INSTALL_LIBDIR}/cmake/SpectralMark")
configure_package_config_file(
  "${CMAKE_CURRENT_SOURCE_DIR}/SpectralMarkConfig.cmake.in"
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfig.cmake"
  INSTALL_DESTINATION "${_config_dir}"
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_LIBDIR)
# 0.x releases break compatibility between minor versions.
write_basic_package_version_file(
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfigVersion.cmake"
  VERSION ${SPECTRALMARK_VERSION}
  COMPATIBILITY SameMinorVersion)
install(FILES
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfig.cmake"
  "${CMAKE_CURRENT_BINARY_DIR}/SpectralMarkConfigVersion.cmake"
  DESTINATION "${_config_dir}")
