# generated from CMakeLists.txt.j2 by cpgdesign 0.1.0, do not edit
# physical_load (double): the controller as a CMake package.
#
#   host:        cmake -S . -B build && cmake --build build && cmake --install build --prefix PREFIX
#   Cortex-M4F:  cmake -S . -B build-m4 -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi-cortex-m4f.cmake
#                && cmake --build build-m4   (also builds physical_load_example.elf, a bare-metal main)
#   consumer:    find_package(physical_load REQUIRED)  then  target_link_libraries(app PRIVATE physical_load::physical_load)
cmake_minimum_required(VERSION 3.16)
project(physical_load VERSION 0.1.0 LANGUAGES C)

if(CPGDESIGN_CORTEX_M4F)  # set by arm-none-eabi-cortex-m4f.cmake
  add_compile_options(${CPGDESIGN_M4_ARCH})
  add_link_options(${CPGDESIGN_M4_ARCH})
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_library(physical_load STATIC physical_load.c)
add_library(physical_load::physical_load ALIAS physical_load)
set_target_properties(physical_load PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER physical_load.h)
target_include_directories(physical_load PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_options(physical_load PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
# The controller calls the C library's math functions (fabs, ...): libm, except where the C library has them.
if(NOT MSVC)
  target_link_libraries(physical_load PUBLIC m)
endif()

install(TARGETS physical_load EXPORT physical_loadTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT physical_loadTargets NAMESPACE physical_load:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/physical_load)
configure_package_config_file(physical_loadConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/physical_loadConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/physical_load)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/physical_loadConfigVersion.cmake
                                 COMPATIBILITY ExactVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/physical_loadConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/physical_loadConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/physical_load)

# The bare-metal example: a SysTick interrupt every PHYSICAL_LOAD_DT calls physical_load_step (Cortex-M4F only).
option(PHYSICAL_LOAD_EXAMPLE "build physical_load_example.elf (needs the Cortex-M4F toolchain file)" ${CPGDESIGN_CORTEX_M4F})
if(PHYSICAL_LOAD_EXAMPLE)
  add_executable(physical_load_example physical_load_example.c physical_load_example_startup.c)
  set_target_properties(physical_load_example PROPERTIES SUFFIX ".elf" C_STANDARD 99 C_STANDARD_REQUIRED ON
                        C_EXTENSIONS OFF)
  target_compile_options(physical_load_example PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes -ffreestanding)
  target_link_options(physical_load_example PRIVATE -nostartfiles -T${CMAKE_CURRENT_SOURCE_DIR}/physical_load_example.ld)
  target_link_libraries(physical_load_example PRIVATE physical_load::physical_load m c gcc)
endif()
