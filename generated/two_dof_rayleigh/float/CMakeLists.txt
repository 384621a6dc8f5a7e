# generated from CMakeLists.txt.j2 by cpgdesign 0.1.0, do not edit
# two_dof_rayleigh (float): the controller as a CMake package.
#
#   host:        cmake -S . -B build && cmake --build build && cmake --install build --prefix PREFIX
#   Cortex-M4F:  cmake -S . -B build-m4 -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi-cortex-m4f.cmake
#                && cmake --build build-m4   (also builds two_dof_rayleigh_example.elf, a bare-metal main)
#   consumer:    find_package(two_dof_rayleigh REQUIRED)  then  target_link_libraries(app PRIVATE two_dof_rayleigh::two_dof_rayleigh)
cmake_minimum_required(VERSION 3.16)
project(two_dof_rayleigh VERSION 0.1.0 LANGUAGES C)

if(CPGDESIGN_CORTEX_M4F)  # set by arm-none-eabi-cortex-m4f.cmake
  add_compile_options(${CPGDESIGN_M4_ARCH})
  add_link_options(${CPGDESIGN_M4_ARCH})
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

add_library(two_dof_rayleigh STATIC two_dof_rayleigh.c)
add_library(two_dof_rayleigh::two_dof_rayleigh ALIAS two_dof_rayleigh)
set_target_properties(two_dof_rayleigh PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                      PUBLIC_HEADER two_dof_rayleigh.h)
target_include_directories(two_dof_rayleigh PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_options(two_dof_rayleigh PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes)
# The controller calls the C library's math functions (fabsf, ...): libm, except where the C library has them.
if(NOT MSVC)
  target_link_libraries(two_dof_rayleigh PUBLIC m)
endif()

install(TARGETS two_dof_rayleigh EXPORT two_dof_rayleighTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        PUBLIC_HEADER DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT two_dof_rayleighTargets NAMESPACE two_dof_rayleigh:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/two_dof_rayleigh)
configure_package_config_file(two_dof_rayleighConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/two_dof_rayleighConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/two_dof_rayleigh)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/two_dof_rayleighConfigVersion.cmake
                                 COMPATIBILITY ExactVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/two_dof_rayleighConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/two_dof_rayleighConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/two_dof_rayleigh)

# The bare-metal example: a SysTick interrupt every TWO_DOF_RAYLEIGH_DT calls two_dof_rayleigh_step (Cortex-M4F only).
option(TWO_DOF_RAYLEIGH_EXAMPLE "build two_dof_rayleigh_example.elf (needs the Cortex-M4F toolchain file)" ${CPGDESIGN_CORTEX_M4F})
if(TWO_DOF_RAYLEIGH_EXAMPLE)
  add_executable(two_dof_rayleigh_example two_dof_rayleigh_example.c two_dof_rayleigh_example_startup.c)
  set_target_properties(two_dof_rayleigh_example PROPERTIES SUFFIX ".elf" C_STANDARD 99 C_STANDARD_REQUIRED ON
                        C_EXTENSIONS OFF)
  target_compile_options(two_dof_rayleigh_example PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes -ffreestanding)
  target_link_options(two_dof_rayleigh_example PRIVATE -nostartfiles -T${CMAKE_CURRENT_SOURCE_DIR}/two_dof_rayleigh_example.ld)
  target_link_libraries(two_dof_rayleigh_example PRIVATE two_dof_rayleigh::two_dof_rayleigh m c gcc)
endif()
