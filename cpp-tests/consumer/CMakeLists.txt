# An out-of-tree consumer: proves an installed copy is usable through find_package alone.
cmake_minimum_required(VERSION 3.16)
project(SpectralMarkConsumer LANGUAGES C)

find_package(SpectralMark 0.1 REQUIRED)

add_executable(consumer main.c)
target_link_libraries(consumer PRIVATE SpectralMark::spectralmark)

add_executable(consumer_static main.c)
target_link_libraries(consumer_static PRIVATE SpectralMark::spectralmark_static)
