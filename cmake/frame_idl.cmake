# The code generation of FRAME's IDL files (idl/frame.idl, idl/ros2/ros2_msgs.idl): each
# vendor's generator writes into its own folder (fastddsgen and idlc both write <name>.h),
# and the generated code is a static library that carries its include folder and its vendor.

# frame_fastdds_idl_library(<target> <idl> <out_dir> [TYPEOBJECT] [DEPENDS <file>...])
# fastddsgen <idl> -> <out_dir>/<name>.cxx, <name>PubSubTypes.cxx (and, with TYPEOBJECT,
# <name>TypeObject.cxx); DEPENDS: further files whose change regenerates it.
function(frame_fastdds_idl_library target idl out_dir)
  cmake_parse_arguments(ARG "TYPEOBJECT" "" "DEPENDS" ${ARGN})
  get_filename_component(name ${idl} NAME_WE)
  set(sources ${out_dir}/${name}.cxx ${out_dir}/${name}PubSubTypes.cxx)
  set(outputs ${out_dir}/${name}.h ${out_dir}/${name}PubSubTypes.h)
  set(flags -replace)
  if(ARG_TYPEOBJECT)
    list(APPEND sources ${out_dir}/${name}TypeObject.cxx)
    list(APPEND outputs ${out_dir}/${name}TypeObject.h)
    list(APPEND flags -typeobject)
  endif()
  get_filename_component(idl_file ${idl} NAME)
  add_custom_command(
    OUTPUT ${outputs} ${sources}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${out_dir}
    COMMAND ${FASTDDSGEN_EXECUTABLE} ${flags} -d ${out_dir} ${idl}
    DEPENDS ${idl} ${ARG_DEPENDS}
    COMMENT "fastddsgen: ${idl_file} -> ${out_dir}"
    VERBATIM)
  add_library(${target} STATIC ${sources})
  target_include_directories(${target} SYSTEM PUBLIC ${out_dir})
  target_link_libraries(${target} PUBLIC fastrtps fastcdr)
endfunction()

# frame_cyclone_idl_library(<target> <idl> <out_dir>)
# idlc <idl> -> <out_dir>/<name>.c, <name>.h
function(frame_cyclone_idl_library target idl out_dir)
  get_filename_component(name ${idl} NAME_WE)
  get_filename_component(idl_file ${idl} NAME)
  add_custom_command(
    OUTPUT ${out_dir}/${name}.h ${out_dir}/${name}.c
    COMMAND ${CMAKE_COMMAND} -E make_directory ${out_dir}
    COMMAND ${CYCLONE_IDLC_EXECUTABLE} -o ${out_dir} ${idl}
    DEPENDS ${idl}
    COMMENT "idlc: ${idl_file} -> ${out_dir}"
    VERBATIM)
  add_library(${target} STATIC ${out_dir}/${name}.c)
  target_include_directories(${target} SYSTEM PUBLIC ${out_dir})
  target_link_libraries(${target} PUBLIC CycloneDDS::ddsc)
endfunction()
