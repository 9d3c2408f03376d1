# Build generated/wam7 into a static library and link main.c against it:
#     cmake -S tests/firmware -B build/firmware [-DGENERATED=/path/to/generated/wam7]
#     cmake --build build/firmware
cmake_minimum_required(VERSION 3.13)
project(wam7_firmware C)

set(GENERATED "${CMAKE_CURRENT_SOURCE_DIR}/../../generated/wam7" CACHE PATH "the generated/wam7 folder")

add_library(wam7_dynamics STATIC "${GENERATED}/wam7_dynamics.c")
target_include_directories(wam7_dynamics PUBLIC "${GENERATED}")
set_target_properties(wam7_dynamics PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(wam7_dynamics PRIVATE -O2 -Wall -Wextra -Werror -pedantic)
target_link_libraries(wam7_dynamics PUBLIC m)

add_executable(main main.c)
set_target_properties(main PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(main PRIVATE -Wall -Wextra -Werror -pedantic)
target_link_libraries(main PRIVATE wam7_dynamics)
