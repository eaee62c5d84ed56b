# The device library on an emulated Cortex-M3: a bare-metal image for QEMU's mps2-an385 board.
#   cmake -S firmware_protocol/qemu -B BUILD -DCMAKE_TOOLCHAIN_FILE=firmware_protocol/qemu/arm-none-eabi.cmake \
#         -DPOSEAUG_PYTHON=.venv/bin/python && cmake --build BUILD
# (firmware_protocol/c/CMakeLists.txt does this as its qemu_device target; `poseaug mock-device
# --qemu` does it when the image is missing). Output: BUILD/poseaug_qemu_device.elf, its map,
# and check_image.sh's report (sizes; no heap, no floating point).
cmake_minimum_required(VERSION 3.13)
project(poseaug_qemu_device C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE MinSizeRel)
endif()
set(POSEAUG_PYTHON "" CACHE FILEPATH "Python with poseaug_stream importable (makes the motion table)")
if(NOT POSEAUG_PYTHON)
  message(FATAL_ERROR "set -DPOSEAUG_PYTHON=<python with poseaug_stream> (e.g. .venv/bin/python): it makes the motion table")
endif()

set(LIB_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../c)
set(TABLE_C ${CMAKE_CURRENT_BINARY_DIR}/motion_table.c)
add_custom_command(
  OUTPUT ${TABLE_C}
  COMMAND ${POSEAUG_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/make_motion_table.py -o ${TABLE_C}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/make_motion_table.py
          ${CMAKE_CURRENT_SOURCE_DIR}/../../poseaug_stream/stream/mock/firmware_table.py
  COMMENT "motion table (generated walk, host encoder's fixed point)")

add_executable(poseaug_qemu_device.elf
  startup.c main.c device.c uart.c clock.c semihost.c txqueue.c ${TABLE_C}
  ${LIB_DIR}/src/poseaug_proto.c ${LIB_DIR}/src/poseaug_proto_gen.c)
target_include_directories(poseaug_qemu_device.elf PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${LIB_DIR}/include)
# The library's rules (firmware_protocol/c/arm/check_device_build.sh): freestanding, soft-float
# ABI so any float arithmetic would show up as a libgcc call, warnings as errors.
set(PA_ARM_FLAGS -mcpu=cortex-m3 -mthumb -mfloat-abi=soft)
target_compile_options(poseaug_qemu_device.elf PRIVATE ${PA_ARM_FLAGS} -ffreestanding -fno-builtin
  -ffunction-sections -fdata-sections -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Werror)
# memcpy/memset of startup.c must not be turned back into calls to themselves
set_source_files_properties(startup.c PROPERTIES COMPILE_OPTIONS "-fno-tree-loop-distribute-patterns")
target_link_options(poseaug_qemu_device.elf PRIVATE ${PA_ARM_FLAGS} -nostdlib -nostartfiles
  -T${CMAKE_CURRENT_SOURCE_DIR}/mps2_an385.ld -Wl,--gc-sections
  -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/poseaug_qemu_device.map)
target_link_libraries(poseaug_qemu_device.elf PRIVATE gcc) # integer helpers only; checked below
set_target_properties(poseaug_qemu_device.elf PROPERTIES LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an385.ld)
add_custom_command(TARGET poseaug_qemu_device.elf POST_BUILD
  COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_image.sh $<TARGET_FILE:poseaug_qemu_device.elf>
  VERBATIM)
