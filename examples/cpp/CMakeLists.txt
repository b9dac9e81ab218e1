# The C++ example (OpenMesh), built against an installed SpectralMark package (see cmake/ and
# docs/c-api.md):
#   cmake -S examples/cpp -B build/example-cpp -DCMAKE_PREFIX_PATH=<prefix>
#   cmake --build build/example-cpp && build/example-cpp/embed_detect_cpp [MESH] [OUT]
cmake_minimum_required(VERSION 3.16)
project(SpectralMarkExampleCpp LANGUAGES CXX)

find_package(SpectralMark 0.1 REQUIRED)
find_package(OpenMesh REQUIRED)

add_executable(embed_detect_cpp embed_detect.cpp)
set_target_properties(embed_detect_cpp PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_link_libraries(embed_detect_cpp PRIVATE SpectralMark::spectralmark OpenMeshCore)
# The bundled mesh of this repository, used when no path is given.
get_filename_component(_mesh "${CMAKE_CURRENT_SOURCE_DIR}/../../data/meshes/bunny.obj" ABSOLUTE)
target_compile_definitions(embed_detect_cpp PRIVATE SM_DEFAULT_MESH="${_mesh}" _USE_MATH_DEFINES)
