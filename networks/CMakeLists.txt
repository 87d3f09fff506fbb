# SUMO networks, built from the plain-XML sources by netconvert.
find_program(NETCONVERT netconvert REQUIRED)
set(IAKNN_NETWORK_DIR ${CMAKE_BINARY_DIR}/networks)
set(IAKNN_NETWORK_DIR ${IAKNN_NETWORK_DIR} PARENT_SCOPE)
set(_nets)
foreach(net us101 i80)
  set(_src ${CMAKE_CURRENT_SOURCE_DIR}/${net})
  set(_out ${IAKNN_NETWORK_DIR}/${net}.net.xml)
  add_custom_command(
    OUTPUT ${_out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${IAKNN_NETWORK_DIR}
    COMMAND ${NETCONVERT} --node-files ${_src}/${net}.nod.xml --edge-files ${_src}/${net}.edg.xml
            --connection-files ${_src}/${net}.con.xml --output-file ${_out}
            --offset.disable-normalization true --no-turnarounds true --no-warnings true
    DEPENDS ${_src}/${net}.nod.xml ${_src}/${net}.edg.xml ${_src}/${net}.con.xml
    COMMENT "netconvert ${net}"
    VERBATIM)
  list(APPEND _nets ${_out})
endforeach()
add_custom_target(networks ALL DEPENDS ${_nets})
