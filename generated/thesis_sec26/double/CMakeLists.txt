# generated from CMakeLists.txt.j2 by cpgdesign 0.1.0, do not edit
# thesis_sec26 (double): the controller as a CMake package.
#
#   host:        cmake -S . -B build && cmake --build build && cmake --install build --prefix PREFIX
#   Cortex-M4F:  cmake -S . -B build-m4 -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi-cortex-m4f.cmake
#                && cmake --build build-m4   (also builds thesis_sec26_example.elf, a bare-metal main)
#   consumer:    find_package(thesis_sec26 REQUIRED)  then  target_link_libraries(app PRIVATE thesis_sec26::thesis_sec26)
cmake_minimum_required(VERSION 3.16)
project(thesis_sec26 VERSION 0.1.0 LANGUAGES C)

if(CPGDESIGN_CORTEX_M4F)  # set by arm-none-eabi-cortex-m4f.cmake
  add_compile_options(${CPGDESIGN_M4_ARCH})
  add_link_options(${CPGDESIGN_M4_ARCH})
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_library(thesis_sec26 STATIC thesis_sec26.c)
add_library(thesis_sec26::thesis_sec26 ALIAS thesis_sec26)
set_target_properties(thesis_sec26 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER thesis_sec26.h)
target_include_directories(thesis_sec26 PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_options(thesis_sec26 PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
# The controller calls the C library's math functions (fabs, ...): libm, except where the C library has them.
if(NOT MSVC)
  target_link_libraries(thesis_sec26 PUBLIC m)
endif()

install(TARGETS thesis_sec26 EXPORT thesis_sec26Targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT thesis_sec26Targets NAMESPACE thesis_sec26:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/thesis_sec26)
configure_package_config_file(thesis_sec26Config.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/thesis_sec26Config.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/thesis_sec26)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/thesis_sec26ConfigVersion.cmake
                                 COMPATIBILITY ExactVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/thesis_sec26Config.cmake ${CMAKE_CURRENT_BINARY_DIR}/thesis_sec26ConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/thesis_sec26)

# The bare-metal example: a SysTick interrupt every THESIS_SEC26_DT calls thesis_sec26_step (Cortex-M4F only).
option(THESIS_SEC26_EXAMPLE "build thesis_sec26_example.elf (needs the Cortex-M4F toolchain file)" ${CPGDESIGN_CORTEX_M4F})
if(THESIS_SEC26_EXAMPLE)
  add_executable(thesis_sec26_example thesis_sec26_example.c thesis_sec26_example_startup.c)
  set_target_properties(thesis_sec26_example PROPERTIES SUFFIX ".elf" C_STANDARD 99 C_STANDARD_REQUIRED ON
                        C_EXTENSIONS OFF)
  target_compile_options(thesis_sec26_example PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes -ffreestanding)
  target_link_options(thesis_sec26_example PRIVATE -nostartfiles -T${CMAKE_CURRENT_SOURCE_DIR}/thesis_sec26_example.ld)
  target_link_libraries(thesis_sec26_example PRIVATE thesis_sec26::thesis_sec26 m c gcc)
endif()
