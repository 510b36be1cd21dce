# framed@.service names /usr/sbin/framed and /usr/share/doc/frame, the package's paths
# (CPACK_PACKAGING_INSTALL_PREFIX /usr). An install to another prefix
# (`cmake --install build --prefix /usr/local`) must not point the unit at a binary that is
# not there, and the prefix is only known at install time (cpack sets it then, not at
# configure time): the unit is rewritten by the install script itself.
set(FRAME_UNIT_SRC ${CMAKE_CURRENT_SOURCE_DIR}/framed@.service)
set(FRAME_UNIT_TMP ${CMAKE_CURRENT_BINARY_DIR}/framed@.service)
install(CODE "
  file(READ \"${FRAME_UNIT_SRC}\" unit)
  string(REPLACE \"/usr/sbin/framed\" \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_SBINDIR}/framed\" unit \"\${unit}\")
  string(REPLACE \"/usr/share/doc/frame\" \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DOCDIR}\" unit \"\${unit}\")
  file(WRITE \"${FRAME_UNIT_TMP}\" \"\${unit}\")
  file(INSTALL DESTINATION \"\${CMAKE_INSTALL_PREFIX}/lib/systemd/system\" TYPE FILE
       PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ FILES \"${FRAME_UNIT_TMP}\")
")
