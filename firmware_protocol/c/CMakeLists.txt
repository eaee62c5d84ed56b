# Host build of the device library, its unit tests, the golden-vector generator, the virtual
# device and the encode benchmark. The Cortex-M cross build is arm/check_device_build.sh.
cmake_minimum_required(VERSION 3.13)
project(poseaug_proto C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # The library must stay warning-free under the flags embedded toolchains commonly use.
  set(PA_LIB_WARNINGS -Wall -Wextra -Wpedantic -Wconversion -Wsign-conversion -Wshadow
      -Wdouble-promotion -Wfloat-equal -Wcast-qual -Wstrict-prototypes -Werror)
  set(PA_TOOL_WARNINGS -Wall -Wextra -Werror)
endif()

add_library(poseaug_proto STATIC src/poseaug_proto.c src/poseaug_proto_gen.c)
target_include_directories(poseaug_proto PUBLIC include)
target_compile_options(poseaug_proto PRIVATE ${PA_LIB_WARNINGS})

set(PA_TOOLS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../tools)
set(PA_VECTORS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../vectors)

add_executable(test_proto tests/test_proto.c)
add_executable(gen_vectors ${PA_TOOLS_DIR}/gen_vectors.c)
add_executable(virtual_device ${PA_TOOLS_DIR}/virtual_device.c)
add_executable(bench_encode ${PA_TOOLS_DIR}/bench_encode.c)
foreach(t test_proto gen_vectors virtual_device bench_encode)
  target_link_libraries(${t} PRIVATE poseaug_proto)
  target_compile_options(${t} PRIVATE ${PA_TOOL_WARNINGS})
endforeach()

enable_testing()
add_test(NAME unit COMMAND test_proto)
# The committed golden vectors must be exactly what the C library produces today.
add_test(NAME golden_vectors
         COMMAND ${CMAKE_COMMAND} -DGEN=$<TARGET_FILE:gen_vectors> -DVDEV=$<TARGET_FILE:virtual_device>
                 -DOUT=${CMAKE_CURRENT_BINARY_DIR}/vectors -DREF=${PA_VECTORS_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_vectors.cmake)

# The device library on an emulated Cortex-M3 (firmware_protocol/qemu): a bare-metal image for
# QEMU's mps2-an385, built with the Arm cross compiler as a project of its own (another
# toolchain) when that compiler is there and POSEAUG_PYTHON (a Python with poseaug_stream, which
# makes the image's motion table) is given; make test-firmware gives both.
set(POSEAUG_PYTHON "" CACHE FILEPATH "Python with poseaug_stream importable (the QEMU image's motion table)")
find_program(PA_ARM_GCC arm-none-eabi-gcc)
if(PA_ARM_GCC AND POSEAUG_PYTHON)
  include(ExternalProject)
  set(PA_QEMU_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../qemu)
  ExternalProject_Add(qemu_device
    SOURCE_DIR ${PA_QEMU_DIR}
    BINARY_DIR ${CMAKE_CURRENT_BINARY_DIR}/qemu
    CMAKE_ARGS -DCMAKE_TOOLCHAIN_FILE=${PA_QEMU_DIR}/arm-none-eabi.cmake -DPOSEAUG_PYTHON=${POSEAUG_PYTHON}
    INSTALL_COMMAND ""
    BUILD_ALWAYS ON)
endif()
