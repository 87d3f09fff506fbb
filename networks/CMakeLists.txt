# SUMO highway networks (US-101, I-80) built from hand-written plain-XML sources.
#
# Included from the top-level CMakeLists.txt with add_subdirectory(networks).
# Produces ${CMAKE_BINARY_DIR}/networks/<name>.net.xml for every network and
# exports to the parent scope:
#   IAKNN_NETWORK_DIR    directory holding the generated *.net.xml files
#   IAKNN_NETWORK_FILES  list of the generated *.net.xml files
# and an INTERFACE target iaknn_network_paths that adds the compile definition
# IAKNN_NETWORK_DIR="<dir>" to whatever links it.
# See README.md in this directory for geometry, edge/lane ids and routes.

find_program(NETCONVERT netconvert REQUIRED)

set(IAKNN_NETWORK_DIR "${CMAKE_BINARY_DIR}/networks")

# netconvert wants SUMO_HOME for XML-schema validation and its type maps; use
# the environment's value, else guess <prefix>/share/sumo next to the binary.
if(DEFINED ENV{SUMO_HOME})
  set(_iaknn_sumo_home_guess "$ENV{SUMO_HOME}")
else()
  get_filename_component(_iaknn_nc_real "${NETCONVERT}" REALPATH)
  get_filename_component(_iaknn_nc_dir "${_iaknn_nc_real}" DIRECTORY)
  get_filename_component(_iaknn_sumo_home_guess "${_iaknn_nc_dir}/../share/sumo" ABSOLUTE)
endif()
set(IAKNN_SUMO_HOME "${_iaknn_sumo_home_guess}" CACHE PATH "SUMO_HOME used while running netconvert")

if(EXISTS "${IAKNN_SUMO_HOME}/data/xsd/nodes_file.xsd")
  # validate the sources against SUMO's local schemas
  set(_iaknn_nc_env ${CMAKE_COMMAND} -E env "SUMO_HOME=${IAKNN_SUMO_HOME}")
  set(_iaknn_nc_validation --xml-validation auto)
else()
  # no local schemas: never try to fetch them from the web
  set(_iaknn_nc_env)
  set(_iaknn_nc_validation --xml-validation never)
endif()

# Options shared by all networks.
#  offset.disable-normalization: keep the authored coordinates (mainline on y = 0,
#                                study area starting at x = 0)
#  no-turnarounds:               no U-turn connections at the dead ends
#  geometry.remove false / junctions.join false: keep every authored node
#  aggregate-warnings:           warnings stay on, but repeated ones are summarised
set(IAKNN_NETCONVERT_OPTIONS
    --offset.disable-normalization true
    --no-turnarounds true
    --geometry.remove false
    --junctions.join false
    --aggregate-warnings 5
    ${_iaknn_nc_validation}
    CACHE INTERNAL "netconvert options for the IAKNN networks")

set(_iaknn_network_files)

# iaknn_add_network(<name>): <name>/<name>.nod.xml + .edg.xml (+ optional .con.xml)
#                            -> ${IAKNN_NETWORK_DIR}/<name>.net.xml
function(iaknn_add_network name)
  set(_src "${CMAKE_CURRENT_SOURCE_DIR}/${name}")
  set(_out "${IAKNN_NETWORK_DIR}/${name}.net.xml")
  set(_inputs --node-files "${_src}/${name}.nod.xml" --edge-files "${_src}/${name}.edg.xml")
  set(_deps "${_src}/${name}.nod.xml" "${_src}/${name}.edg.xml")
  if(EXISTS "${_src}/${name}.con.xml")
    list(APPEND _inputs --connection-files "${_src}/${name}.con.xml")
    list(APPEND _deps "${_src}/${name}.con.xml")
  endif()
  add_custom_command(
    OUTPUT "${_out}"
    COMMAND ${CMAKE_COMMAND} -E make_directory "${IAKNN_NETWORK_DIR}"
    COMMAND ${_iaknn_nc_env} "${NETCONVERT}" ${_inputs} ${IAKNN_NETCONVERT_OPTIONS}
            --output-file "${_out}"
    DEPENDS ${_deps}
    COMMENT "netconvert: building networks/${name}.net.xml"
    VERBATIM)
  set(_iaknn_network_files ${_iaknn_network_files} "${_out}" PARENT_SCOPE)
endfunction()

iaknn_add_network(us101)
iaknn_add_network(us101-weave)  # us101 with its bottleneck inside the study area (us101-0750)
iaknn_add_network(i80)
iaknn_add_network(lane1)  # tests: one lane, ends 60 m after the study area
iaknn_add_network(lane2)  # tests: two lanes (closed-loop lane changes)
iaknn_add_network(curve)  # tests: an S-curve with an on-ramp

add_custom_target(networks ALL DEPENDS ${_iaknn_network_files})

add_library(iaknn_network_paths INTERFACE)
target_compile_definitions(iaknn_network_paths INTERFACE
    IAKNN_NETWORK_DIR="${IAKNN_NETWORK_DIR}")

set(IAKNN_NETWORK_DIR "${IAKNN_NETWORK_DIR}" PARENT_SCOPE)
set(IAKNN_NETWORK_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}" PARENT_SCOPE)
# The same options for networks the harness builds at run time (given by path).
set(IAKNN_NETCONVERT_OPTIONS_STR "${IAKNN_NETCONVERT_OPTIONS}" PARENT_SCOPE)
set(NETCONVERT "${NETCONVERT}" PARENT_SCOPE)
if(_iaknn_nc_env)
  set(IAKNN_NETCONVERT_SUMO_HOME "${IAKNN_SUMO_HOME}" PARENT_SCOPE)
else()
  set(IAKNN_NETCONVERT_SUMO_HOME "" PARENT_SCOPE)
endif()
set(IAKNN_NETWORK_FILES ${_iaknn_network_files} PARENT_SCOPE)
