# generated from cmake_toolchain_m4.cmake.j2 by cpgdesign 0.1.0, do not edit
# physical_load (double): CMake toolchain file for a Cortex-M4F (arm-none-eabi-gcc, single-precision FPU,
# hard float ABI), the flags of the generated Makefile's m4 target.
#   cmake -S . -B build-m4 -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi-cortex-m4f.cmake
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(CMAKE_C_FLAGS_INIT "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(CMAKE_C_FLAGS_RELEASE_INIT "-O2")
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type")
endif()
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CPGDESIGN_CORTEX_M4F ON)
# The architecture flags again as a list: CMakeLists.txt adds them to every target, so a
# -DCMAKE_C_FLAGS=... on the command line (which replaces CMAKE_C_FLAGS_INIT) keeps them.
set(CPGDESIGN_M4_ARCH -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard)
