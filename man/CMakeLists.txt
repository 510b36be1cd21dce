# framed(8) and frame(1), generated at build time from the programs' own --help (help2man,
# man/make_man.sh), so the pages cannot drift from the CLI. Installed gzipped.
find_program(HELP2MAN help2man)
if(NOT HELP2MAN)
  message(FATAL_ERROR "help2man not found: the man pages are generated from --help "
                      "(scripts/setup.sh installs the Debian package help2man)")
endif()

set(FRAME_MAN_PAGES)
# frame_man_page(TARGET SECTION NAME): <target>.<section>.gz from `<target> --help`.
function(frame_man_page target section name)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/${target}.${section}.gz)
  add_custom_command(OUTPUT ${out}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/make_man.sh $<TARGET_FILE:${target}> ${section} "${name}"
            ${CMAKE_CURRENT_SOURCE_DIR}/${target}.h2m ${out}
    DEPENDS ${target} ${CMAKE_CURRENT_SOURCE_DIR}/make_man.sh ${CMAKE_CURRENT_SOURCE_DIR}/${target}.h2m
    COMMENT "man page ${target}(${section}) from ${target} --help"
    VERBATIM)
  install(FILES ${out} DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
  set(FRAME_MAN_PAGES ${FRAME_MAN_PAGES} ${out} PARENT_SCOPE)
endfunction()

frame_man_page(framed 8 "FRAME map-merging daemon")
frame_man_page(frame 1 "FRAME map-merging command line")
# Part of `all`: `cmake --install` and cpack find the pages built.
add_custom_target(man ALL DEPENDS ${FRAME_MAN_PAGES})
