# generated from CMakeLists.txt.j2 by cpgdesign 0.1.0, do not edit
# thesis_fig34 (double): the controller as a CMake package.
#
#   host:        cmake -S . -B build && cmake --build build && cmake --install build --prefix PREFIX
#   Cortex-M4F:  cmake -S . -B build-m4 -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi-cortex-m4f.cmake
#                && cmake --build build-m4   (also builds thesis_fig34_example.elf, a bare-metal main)
#   consumer:    find_package(thesis_fig34 REQUIRED)  then  target_link_libraries(app PRIVATE thesis_fig34::thesis_fig34)
cmake_minimum_required(VERSION 3.16)
project(thesis_fig34 VERSION 0.1.0 LANGUAGES C)

if(CPGDESIGN_CORTEX_M4F)  # set by arm-none-eabi-cortex-m4f.cmake
  add_compile_options(${CPGDESIGN_M4_ARCH})
  add_link_options(${CPGDESIGN_M4_ARCH})
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_library(thesis_fig34 STATIC thesis_fig34.c)
add_library(thesis_fig34::thesis_fig34 ALIAS thesis_fig34)
set_target_properties(thesis_fig34 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER thesis_fig34.h)
target_include_directories(thesis_fig34 PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_options(thesis_fig34 PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
# The controller calls the C library's math functions (fabs, ...): libm, except where the C library has them.
if(NOT MSVC)
  target_link_libraries(thesis_fig34 PUBLIC m)
endif()

install(TARGETS thesis_fig34 EXPORT thesis_fig34Targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT thesis_fig34Targets NAMESPACE thesis_fig34:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/thesis_fig34)
configure_package_config_file(thesis_fig34Config.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/thesis_fig34Config.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/thesis_fig34)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/thesis_fig34ConfigVersion.cmake
                                 COMPATIBILITY ExactVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/thesis_fig34Config.cmake ${CMAKE_CURRENT_BINARY_DIR}/thesis_fig34ConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/thesis_fig34)

# The bare-metal example: a SysTick interrupt every THESIS_FIG34_DT calls thesis_fig34_step (Cortex-M4F only).
option(THESIS_FIG34_EXAMPLE "build thesis_fig34_example.elf (needs the Cortex-M4F toolchain file)" ${CPGDESIGN_CORTEX_M4F})
if(THESIS_FIG34_EXAMPLE)
  add_executable(thesis_fig34_example thesis_fig34_example.c thesis_fig34_example_startup.c)
  set_target_properties(thesis_fig34_example PROPERTIES SUFFIX ".elf" C_STANDARD 99 C_STANDARD_REQUIRED ON
                        C_EXTENSIONS OFF)
  target_compile_options(thesis_fig34_example PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes -ffreestanding)
  target_link_options(thesis_fig34_example PRIVATE -nostartfiles -T${CMAKE_CURRENT_SOURCE_DIR}/thesis_fig34_example.ld)
  target_link_libraries(thesis_fig34_example PRIVATE thesis_fig34::thesis_fig34 m c gcc)
endif()
