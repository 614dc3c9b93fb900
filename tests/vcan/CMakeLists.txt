# vcan loopback tests: real SocketCAN, never a mock. Each test runs under scripts/vcan-vm.sh,
# which brings up vcan0.. and vcanfd0.. natively when this kernel can, and otherwise inside a
# QEMU guest with Debian's kernel (our CI machines have no CAN). `ctest -L vcan` runs only them,
# `ctest -LE vcan` everything else.
option(ILCAN_VCAN_TESTS "Register the vcan tests (natively or in a QEMU guest)" ON)

# ilcan_add_vcan_test(NAME <name> COMMAND <program-or-target> [args...]
#                     [BUSES <n>] [FD_BUSES <m>] [TIMEOUT <s>] [RW <dir>...]
#                     [WORKING_DIRECTORY <dir>] [LABELS <label>...] [ENVIRONMENT <VAR=value>...])
#
# Registers a ctest test that runs COMMAND with n classic buses vcan0.. (default 2) and m FD
# buses vcanfd0.. (default 1). COMMAND's first word may be an executable target defined before
# the call. TIMEOUT [s] (default 600) bounds the command; ctest's own limit adds room for the
# guest to boot and to report. The build tree, the working directory (default: the current
# binary dir) and RW dirs are shared and writable in a guest; /tmp is private to it. ENVIRONMENT
# reaches the command like the rest of ctest's environment. Parallel tests (ctest -j) each get
# their own buses. One test per binary: a guest boot costs seconds, so do not wrap the per-case
# tests of gtest_discover_tests.
function(ilcan_add_vcan_test)
  cmake_parse_arguments(PARSE_ARGV 0 arg ""
    "NAME;BUSES;FD_BUSES;TIMEOUT;WORKING_DIRECTORY" "COMMAND;RW;LABELS;ENVIRONMENT")
  if(NOT arg_NAME OR NOT arg_COMMAND)
    message(FATAL_ERROR "ilcan_add_vcan_test: NAME and COMMAND are required")
  endif()
  if(arg_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR
      "ilcan_add_vcan_test(${arg_NAME}): unknown arguments: ${arg_UNPARSED_ARGUMENTS}")
  endif()
  if(NOT ILCAN_VCAN_TESTS)
    return()
  endif()
  foreach(opt BUSES FD_BUSES TIMEOUT)
    if(DEFINED arg_${opt} AND NOT arg_${opt} MATCHES "^[0-9]+$")
      message(FATAL_ERROR
        "ilcan_add_vcan_test(${arg_NAME}): ${opt} takes a number, not '${arg_${opt}}'")
    endif()
  endforeach()
  if(NOT DEFINED arg_BUSES)
    set(arg_BUSES 2)
  endif()
  if(NOT DEFINED arg_FD_BUSES)
    set(arg_FD_BUSES 1)
  endif()
  if(NOT DEFINED arg_TIMEOUT)
    set(arg_TIMEOUT 600)
  endif()
  if(NOT arg_WORKING_DIRECTORY)
    set(arg_WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endif()

  # add_test resolves a target name only in the first word, which is the runner here. The rest
  # is cut off as text: list(POP_FRONT) would unescape a ';' inside an argument and split it.
  list(GET arg_COMMAND 0 program)
  string(LENGTH "${program}" program_length)
  string(SUBSTRING "${arg_COMMAND}" ${program_length} -1 args)
  string(REGEX REPLACE "^;" "" args "${args}")
  if(TARGET ${program})
    set(program $<TARGET_FILE:${program}>)
  endif()

  # Found from this file, not from the caller's project, so a parent project works too.
  cmake_path(SET runner NORMALIZE "${CMAKE_CURRENT_FUNCTION_LIST_DIR}/../../scripts/vcan-vm.sh")
  set(rw_args --rw ${PROJECT_BINARY_DIR})
  foreach(dir IN LISTS arg_RW)
    list(APPEND rw_args --rw ${dir})
  endforeach()

  add_test(NAME ${arg_NAME}
    COMMAND ${runner} --buses ${arg_BUSES} --fd-buses ${arg_FD_BUSES} --timeout ${arg_TIMEOUT}
            ${rw_args} -- ${program} ${args}
    WORKING_DIRECTORY ${arg_WORKING_DIRECTORY})
  math(EXPR ctest_timeout "${arg_TIMEOUT} + 120")
  set(labels vcan ${arg_LABELS})
  # PROCESSORS 2: a guest runs two emulated CPUs, so ctest -j should count it twice.
  set_tests_properties(${arg_NAME} PROPERTIES
    LABELS "${labels}"
    TIMEOUT ${ctest_timeout}
    PROCESSORS 2
    FIXTURES_REQUIRED ilcan_vcan_vm)
  if(arg_ENVIRONMENT)
    set_tests_properties(${arg_NAME} PROPERTIES ENVIRONMENT "${arg_ENVIRONMENT}")
  endif()

  # Once per build tree: fetch the guest kernel and build the initramfs before any test needs
  # them (a no-op where the tests run natively), so that time is not charged to a test.
  # (A global flag: if(TEST) sees only the current directory's tests.)
  get_property(have_prepare GLOBAL PROPERTY ILCAN_VCAN_VM_PREPARE)
  if(NOT have_prepare)
    set_property(GLOBAL PROPERTY ILCAN_VCAN_VM_PREPARE ON)
    add_test(NAME vcan_vm_prepare COMMAND ${runner} --prepare)
    set_tests_properties(vcan_vm_prepare PROPERTIES
      LABELS vcan TIMEOUT 1200 FIXTURES_SETUP ilcan_vcan_vm)
  endif()
endfunction()

if(ILCAN_BUILD_TESTS)
  # can-utils end to end: proves the buses are a real SocketCAN.
  ilcan_add_vcan_test(NAME vcan_smoke_can_utils
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/smoke_can_utils.sh
    TIMEOUT 300)
endif()

if(ILCAN_BUILD_TESTS AND TARGET ilcan::sim)
  # Our SocketCAN bus, can-utils interplay, and the bus-devices boot captured by real candump,
  # in one binary and one guest boot: vcan0..vcan2 (the default robot's buses) and vcanfd0.
  # runner_vcan_test.cpp counts allocations: the binary links the counter, which replaces the
  # global allocation functions (counting only while armed).
  add_executable(ilcan_vcan_tests socketcan_vcan_test.cpp bus_devices_vcan_test.cpp
                 runner_vcan_test.cpp ${CMAKE_CURRENT_SOURCE_DIR}/../common/alloc_counter.cpp)
  target_link_libraries(ilcan_vcan_tests PRIVATE ilcan_test_main ilcan::drivers ilcan::sim
                        ilcan::rt ilcan_warnings)
  target_compile_definitions(ilcan_vcan_tests PRIVATE
    ILCAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ILCAN_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(TARGET ilcan)
    add_dependencies(ilcan_vcan_tests ilcan)  # the boot test decodes with `ilcan trace decode`
  endif()
  ilcan_add_vcan_test(NAME vcan_ilcan_tests COMMAND ilcan_vcan_tests --gtest_brief=0
    BUSES 3 FD_BUSES 1 TIMEOUT 900)
endif()

if(ILCAN_BUILD_TESTS AND TARGET ilcan AND TARGET ilcan-rt AND TARGET ilcan::sim)
  # ilcan-rt and `ilcan sim` as separate processes on vcan0..vcan2 with real candump -l beside
  # them: the controller completes, its trace equals candump's capture, the robot moved.
  ilcan_add_vcan_test(NAME vcan_rt_sim
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/rt_sim_vcan.sh $<TARGET_FILE:ilcan>
            $<TARGET_FILE:ilcan-rt> ${PROJECT_SOURCE_DIR}
    BUSES 3 FD_BUSES 0 TIMEOUT 600)
  # `ilcan experiment --bus vcan0,vcan1,vcan2`, shortened (one setting, one learn step, a short
  # line): ilcan sim + candump -l + ilcan-rt per run, the learn step on candump's capture.
  ilcan_add_vcan_test(NAME vcan_experiment
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/experiment_vcan.sh $<TARGET_FILE:ilcan>
            $<TARGET_FILE:ilcan-rt> ${PROJECT_SOURCE_DIR}
    BUSES 3 FD_BUSES 0 TIMEOUT 900)
  if(TEST vcan_experiment)
    # 77: the emulated guest was too slow for a run to learn from (experiment_vcan.sh).
    set_tests_properties(vcan_experiment PROPERTIES SKIP_RETURN_CODE 77)
  endif()
endif()

if(ILCAN_BUILD_TESTS AND TARGET ilcan AND TARGET ilcan-rt AND TARGET ilcan::sim)
  # The README's learning loop by hand, run 0: `ilcan tables init`, `ilcan sim --start-from`
  # the tables, `ilcan-rt` playing them on vcan0..vcan2 (slow motion in the VM): the controller
  # completes, the motors started at the first reference, the TCP ran the square.
  ilcan_add_vcan_test(NAME vcan_hand_flow
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hand_flow_vcan.sh $<TARGET_FILE:ilcan>
            $<TARGET_FILE:ilcan-rt> ${PROJECT_SOURCE_DIR}
    BUSES 3 FD_BUSES 0 TIMEOUT 600)
endif()

if(ILCAN_BUILD_TESTS AND TARGET ilcan AND TARGET ilcan-rt AND TARGET ilcan::sim)
  # Faults of ilcan-rt against `ilcan sim` on vcan0..vcan2 (slow motion in the VM): kill -9, a
  # foreign NMT stop, an interface down, an injected EMCY; after each every drive's 0x6041 is
  # read by SDO with an independent client (sdo_read.py): none left in operation enabled.
  ilcan_add_vcan_test(NAME vcan_rt_faults
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/rt_faults_vcan.sh $<TARGET_FILE:ilcan>
            $<TARGET_FILE:ilcan-rt> ${PROJECT_SOURCE_DIR}
    BUSES 3 FD_BUSES 0 TIMEOUT 600)
endif()

if(ILCAN_BUILD_TESTS AND TARGET ilcan AND TARGET ilcan::sim)
  # CANopen conformance against an independent stack (issue 16): node-canopen (npm `canopen`,
  # installed by scripts/setup.sh outside the repository) bridged to vcan by
  # tests/conformance/can_bridge.py, as the master of `ilcan sim`'s drive and IMU: NMT,
  # heartbeat, SDO expedited/segmented, abort codes, PDO rules, EMCY, TPDO contents.
  ilcan_add_vcan_test(NAME vcan_conformance_master
    COMMAND bash ${PROJECT_SOURCE_DIR}/tests/conformance/master_vs_sim_vcan.sh
            $<TARGET_FILE:ilcan> ${PROJECT_SOURCE_DIR}
    BUSES 3 FD_BUSES 0 TIMEOUT 300 LABELS conformance)
endif()

if(ILCAN_BUILD_TESTS AND TARGET ilcan AND TARGET ilcan-rt)
  # ilcan-rt against node-canopen devices built from EDS files (tests/conformance/eds/): the
  # boot every SDO of which the devices accept, checked against CiA 301's PDO rules by the
  # devices; a full run completes, a minimal drive stops the boot naming the missing object.
  ilcan_add_vcan_test(NAME vcan_conformance_rt
    COMMAND bash ${PROJECT_SOURCE_DIR}/tests/conformance/rt_vs_node_vcan.sh
            $<TARGET_FILE:ilcan> $<TARGET_FILE:ilcan-rt> ${PROJECT_SOURCE_DIR}
    BUSES 3 FD_BUSES 0 TIMEOUT 400 LABELS conformance)
endif()
