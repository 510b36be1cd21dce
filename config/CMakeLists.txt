# frame_config: the YAML robot config (config.hpp). Used by framed and `frame merge --config`.
add_library(frame_config STATIC config.cpp)
target_link_libraries(frame_config PUBLIC frame_core_deps yaml-cpp)
target_compile_options(frame_config PRIVATE ${FRAME_WARNINGS})

# Installed: the defaults and the example swarm as templates for /etc/frame/NAME.yaml (the
# package puts nothing in /etc: the operator's config is the operator's), the schema as doc.
include(GNUInstallDirs)
install(FILES defaults.yaml DESTINATION ${CMAKE_INSTALL_DATADIR}/frame)
install(DIRECTORY examples DESTINATION ${CMAKE_INSTALL_DATADIR}/frame FILES_MATCHING PATTERN "*.yaml")
install(FILES SCHEMA.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
