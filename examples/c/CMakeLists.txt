# The C example, built against an installed SpectralMark package (see cmake/ and docs/c-api.md):
#   cmake -S examples/c -B build/example-c -DCMAKE_PREFIX_PATH=<prefix>
#   cmake --build build/example-c && build/example-c/embed_detect_c [MESH.obj]
cmake_minimum_required(VERSION 3.16)
project(SpectralMarkExampleC LANGUAGES C)

find_package(SpectralMark 0.1 REQUIRED)

add_executable(embed_detect_c embed_detect.c)
set_target_properties(embed_detect_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_link_libraries(embed_detect_c PRIVATE SpectralMark::spectralmark)
# The bundled mesh of this repository, used when no path is given.
get_filename_component(_mesh "${CMAKE_CURRENT_SOURCE_DIR}/../../data/meshes/bunny.obj" ABSOLUTE)
target_compile_definitions(embed_detect_c PRIVATE SM_DEFAULT_MESH="${_mesh}")
