# frame_config: the YAML robot config (config.hpp). Used by framed and `frame merge --config`.
add_library(frame_config STATIC config.cpp)
target_link_libraries(frame_config PUBLIC frame_core_deps yaml-cpp)
target_compile_options(frame_config PRIVATE ${FRAME_WARNINGS})
