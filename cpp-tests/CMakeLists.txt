# C and C++ tests of the spectralmark C ABI, against an installed SpectralMark package
# (cpp-tests/run.sh installs one into cpp-tests/build/prefix and passes CMAKE_PREFIX_PATH).
cmake_minimum_required(VERSION 3.16)
project(SpectralMarkTests LANGUAGES C CXX)

set(SM_MESH_DIR "" CACHE PATH "directory of the test meshes (default <repo>/data/meshes)")
option(SM_SANITIZE "build with -fsanitize=address,undefined and register only the quick tests" OFF)
if(NOT SM_MESH_DIR)
  get_filename_component(SM_MESH_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../data/meshes" ABSOLUTE)
endif()

find_package(SpectralMark 0.1 REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(CGAL REQUIRED)
find_package(Threads REQUIRED)

if(SM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# The checked-in header must compile cleanly on its own in both languages.
add_executable(header_check_c99 header_check.c)
set_target_properties(header_check_c99 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(header_check_c99 PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(header_check_c99 PRIVATE SpectralMark::spectralmark)

add_executable(header_check_cxx17 header_check.cpp)
set_target_properties(header_check_cxx17 PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)
target_compile_options(header_check_cxx17 PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(header_check_cxx17 PRIVATE SpectralMark::spectralmark)

# A program built against this header, run against this library and (cpp-tests/run.sh)
# against a build simulating the next release, whose SmParams has grown.
add_executable(abi_grown abi_grown.c)
set_target_properties(abi_grown PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(abi_grown PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(abi_grown PRIVATE SpectralMark::spectralmark m)

# Soak: 1,000 embed + detect calls, every method, 4 threads; resident memory bounded.
add_executable(soak soak.c)
set_target_properties(soak PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_compile_options(soak PRIVATE -Wall -Wextra -Werror)
target_link_libraries(soak PRIVATE SpectralMark::spectralmark Threads::Threads)

add_executable(sm_tests tests.cpp)
set_target_properties(sm_tests PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
# GCC 12 reports a false maybe-uninitialized inside OpenMesh's property containers.
target_compile_options(sm_tests PRIVATE -Wall -Wextra -Wno-maybe-uninitialized)
target_compile_definitions(sm_tests PRIVATE SM_MESH_DIR="${SM_MESH_DIR}" _USE_MATH_DEFINES)
target_link_libraries(sm_tests PRIVATE SpectralMark::spectralmark OpenMeshCore OpenMeshTools CGAL::CGAL Threads::Threads)

enable_testing()
add_test(NAME header_c99 COMMAND header_check_c99)
add_test(NAME header_cxx17 COMMAND header_check_cxx17)
add_test(NAME bad_inputs COMMAND sm_tests bad_inputs)
add_test(NAME abi_grown:current COMMAND abi_grown ${SM_MESH_DIR}/spot.obj current)

if(SM_SANITIZE)
  set(_moment_meshes cow.obj spot.obj horse.obj bunny-open.obj)
  add_test(NAME inplace COMMAND sm_tests inplace)
  add_test(NAME verdict COMMAND sm_tests verdict)
  add_test(NAME defaults COMMAND sm_tests defaults)
  add_test(NAME progress COMMAND sm_tests progress)
  add_test(NAME threads COMMAND sm_tests threads)
  add_test(NAME roundtrip_f32:rocker-arm.obj COMMAND sm_tests roundtrip_f32:rocker-arm.obj)
else()
  set(_moment_meshes bunny.obj bunny-open.obj cow.obj fandisk.obj homer.obj horse.obj rocker-arm.obj spot.obj)
  foreach(_m bunny.obj horse.obj rocker-arm.obj)
    add_test(NAME roundtrip_attacks:${_m} COMMAND sm_tests roundtrip_attacks:${_m})
    add_test(NAME roundtrip_f32:${_m} COMMAND sm_tests roundtrip_f32:${_m})
  endforeach()
  add_test(NAME inplace COMMAND sm_tests inplace)
  add_test(NAME verdict COMMAND sm_tests verdict)
  add_test(NAME defaults COMMAND sm_tests defaults)
  add_test(NAME progress COMMAND sm_tests progress)
  add_test(NAME threads COMMAND sm_tests threads)
  # Not under the sanitizers: their allocators' resident memory is not the library's.
  add_test(NAME soak COMMAND soak ${SM_MESH_DIR}/spot.obj 1000 4)
endif()
foreach(_m ${_moment_meshes})
  add_test(NAME moments:${_m} COMMAND sm_tests moments:${_m})
endforeach()

get_property(_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${_tests} PROPERTIES TIMEOUT 900)
