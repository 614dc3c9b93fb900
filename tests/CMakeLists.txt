# Tests mirror the modules. Every test binary links test_main (gtest + --seed/--count).
if(ILCAN_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_library(ilcan_test_main STATIC common/test_main.cpp)
  target_include_directories(ilcan_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
  target_link_libraries(ilcan_test_main PUBLIC GTest::gtest PRIVATE ilcan_warnings)

  # ilcan_add_test_dir(<module> <libs...>): one binary per module from tests/<module>/*.cpp.
  function(ilcan_add_test_dir module)
    file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
    add_executable(ilcan_${module}_tests ${srcs})
    target_link_libraries(ilcan_${module}_tests PRIVATE ilcan_test_main ${ARGN} ilcan_warnings)
    target_compile_definitions(ilcan_${module}_tests PRIVATE
      ILCAN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ILCAN_BINARY_DIR="${PROJECT_BINARY_DIR}")
    gtest_discover_tests(ilcan_${module}_tests PROPERTIES LABELS "unit;${module}"
                         DISCOVERY_TIMEOUT 60)
  endfunction()

  ilcan_add_test_dir(io ilcan::io)
  ilcan_add_test_dir(drivers ilcan::drivers)
  ilcan_add_test_dir(config ilcan::config)
  ilcan_add_test_dir(rt ilcan::rt)
  if(TARGET ilcan::control)
    ilcan_add_test_dir(control ilcan::control)
  endif()
  if(TARGET ilcan::model)
    ilcan_add_test_dir(model ilcan::model)
  endif()
  if(TARGET ilcan::sim)
    ilcan_add_test_dir(sim ilcan::sim)
    ilcan_add_test_dir(integration ilcan::sim ilcan::rt ilcan::study)
  endif()
  file(GLOB _estimation_tests ${CMAKE_CURRENT_SOURCE_DIR}/estimation/*.cpp)
  if(TARGET ilcan::estimation AND _estimation_tests)
    ilcan_add_test_dir(estimation ilcan::estimation ilcan::sim)
  endif()
  file(GLOB _ilc_tests ${CMAKE_CURRENT_SOURCE_DIR}/ilc/*.cpp)
  if(TARGET ilcan::ilc AND _ilc_tests)
    ilcan_add_test_dir(ilc ilcan::ilc ilcan::sim)
  endif()
  if(TARGET ilcan::identification AND TARGET ilcan::study)
    ilcan_add_test_dir(identification ilcan::identification ilcan::study ilcan::sim)
  endif()
endif()

foreach(sub vcan fuzz bench bench_model bench_estimation bench_rt bench_study install drivers_alloc rt_alloc)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()

# The command line as users meet it: help, refusal of an overloaded bus, a malformed trace.
if(ILCAN_BUILD_TESTS AND ILCAN_BUILD_APPS)
  function(ilcan_cli_test name regex)
    add_test(NAME cli.${name} COMMAND ilcan ${ARGN} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.${name} PROPERTIES LABELS "unit;cli" PASS_REGULAR_EXPRESSION "${regex}")
  endfunction()
  ilcan_cli_test(help "trace.*busload" --help)
  ilcan_cli_test(busload_default "all 3 bus\\(es\\) within their limits" busload config/default.yaml)
  ilcan_cli_test(busload_fd "canfd0.*ok" busload config/fd.yaml)
  ilcan_cli_test(busload_overloaded
    "overloaded.yaml:5: buses\\[0\\] 'can0': one 1000 us cycle needs 1770.0 us"
    busload tests/data/overloaded.yaml)
  ilcan_cli_test(trace_stats_help "gap" trace stats --help)
  ilcan_cli_test(trace_bad_line "bad.log:2: " trace stats tests/data/bad.log)
  ilcan_cli_test(trace_skip_bad "skipped 1 malformed line" trace stats --skip-bad tests/data/bad.log)
  # Issue 20, item 3: ASC and TRC in, with the same malformed-line policy.
  ilcan_cli_test(trace_asc_bad_line "bad.asc:5: expected data byte 4 of 4 but found end of line"
    trace stats tests/data/bad.asc)
  ilcan_cli_test(trace_trc_bad_line "bad.trc:5: expected data byte 4 of 4 \\(two hex digits\\) but found 'ZZ'"
    trace cat tests/data/bad.trc)
  ilcan_cli_test(trace_asc_cat
    "\\(1797561936.000100\\) can0 123#DEADBEEF R\n\\(1797561936.001100\\) can1 123#DEADBEEF T\n"
    trace cat --skip-bad tests/data/bad.asc)
  ilcan_cli_test(trace_trc_skip_bad "bad.trc: skipped 1 malformed line" trace stats --skip-bad tests/data/bad.trc)
  ilcan_cli_test(trace_cat_roundtrip "\\(1700000000.000100\\) can0 123#DEADBEEF\n\\(1700000000.001100\\) can0 123#DEADBEEF\n" trace cat tests/data/bad.log --skip-bad)
  # The offline learning loop on the command line: help texts, iteration-0 tables, bad input.
  ilcan_cli_test(experiment_help "four-setting|ILC setting" experiment --help)
  ilcan_cli_test(learn_help "atomically" learn --help)
  ilcan_cli_test(eds_check "joint j1 \\(node 1 on can0\\): .*cia402_drive.eds.*0x6072:00 write \\(max torque\\): rw ok.*=> the boot fits this EDS"
    eds check config/profiles.yaml)
  ilcan_cli_test(tables_init "wrote .*tables0.csv: trajectory 'square', 1294 samples"
    tables init --out ${PROJECT_BINARY_DIR}/tables0.csv)
  ilcan_cli_test(learn_bad_setting "RefILC\\(L\\)\\+TrqILC\\(L\\)" learn --trace tests/data/bad.log
    --tables ${PROJECT_BINARY_DIR}/tables0.csv --setting NoSuchILC --out ${PROJECT_BINARY_DIR}/never.csv)
  set_tests_properties(cli.learn_bad_setting PROPERTIES DEPENDS cli.tables_init)
  # --q-cutoff: one value for every joint or one per joint, nothing in between.
  ilcan_cli_test(experiment_q_cutoff_count "--q-cutoff: 2 values; expected 1 \\(every joint\\) or 6"
    experiment --q-cutoff 0.6,0.7 --iterations 0 --out ${PROJECT_BINARY_DIR}/never-study)
  # Issue 18: one way to set Q, the update form by name, identification options.
  ilcan_cli_test(experiment_q_auto_and_cutoff "--q-auto and --q-cutoff: give one of them"
    experiment --q-auto --q-cutoff 0.5 --iterations 0 --out ${PROJECT_BINARY_DIR}/never-study)
  ilcan_cli_test(experiment_update_bad "--update: bogus not in \\{increment,literal\\}"
    experiment --update bogus)
  ilcan_cli_test(experiment_identify_sim_only "--identify: only with --bus sim"
    experiment --identify --bus vcan0 --out ${PROJECT_BINARY_DIR}/never-study)
  # Issue 17: effects of a preset switched off by name; an unknown name lists the valid ones.
  ilcan_cli_test(experiment_realism_off_bad
    "--realism-off: realism: unknown effect 'imu-fir'; expected one of tool, payload, kinematics, backlash"
    experiment --realism real --realism-off kinematics,imu-fir --iterations 0
    --out ${PROJECT_BINARY_DIR}/never-study)
  # Issue 17's done-when: the realistic robot is the default of the study and of `ilcan sim`
  # (the vcan tests' sim and the lockstep study must get the same one).
  ilcan_cli_test(experiment_realism_default "--realism TEXT:\\{ideal,paper,real\\}=real"
    experiment --help)
  ilcan_cli_test(experiment_realism_off_and_only "--realism-off and --realism-only together; give one"
    experiment --realism real --realism-off backlash --realism-only kinematics --iterations 0
    --out ${PROJECT_BINARY_DIR}/never-study)
  ilcan_cli_test(identify_help "95 % confidence" identify --help)
  ilcan_cli_test(tables_init_prints_q "Q of --q-cutoff \\(load-side learning\\)"
    tables init --out ${PROJECT_BINARY_DIR}/tables0-q.csv)
  # Slow motion is for real processes against `ilcan sim` only, and bounded.
  ilcan_cli_test(experiment_time_scale_sim "--time-scale: only with --bus <interfaces>"
    experiment --time-scale 20 --iterations 0 --out ${PROJECT_BINARY_DIR}/never-study)
  ilcan_cli_test(learn_time_scale_range "--time-scale: Value 0 not in range 1 to 100"
    learn --trace tests/data/bad.log --tables ${PROJECT_BINARY_DIR}/tables0.csv --time-scale 0
    --out ${PROJECT_BINARY_DIR}/never.csv)
  # ilcan sim --start-from: the tables are read and checked against the configuration before
  # any bus is opened (these run without SocketCAN); each error says what, where, expected.
  if(TARGET ilcan::sim)
    ilcan_cli_test(sim_help_start_from "--start-from.*first motor-side reference" sim --help)
    ilcan_cli_test(sim_realism_default "--realism TEXT:\\{ideal,paper,real\\}=real" sim --help)
    ilcan_cli_test(sim_start_from_missing
      "--start-from: tests/data/no-such-tables.csv: cannot open the tables file: No such file or directory"
      sim --config config/default.yaml --start-from tests/data/no-such-tables.csv)
    ilcan_cli_test(sim_start_from_mismatch
      "--start-from tests/data/tables-other-robot.csv: the tables do not match the robot configuration config/default.yaml:\ntests/data/tables-other-robot.csv:3: robot: expected 'fanuc-m16ib20' \\(robot of default.yaml\\), found 'other-robot'\ntests/data/tables-other-robot.csv:5: sample_period_s: expected 0.001 s"
      sim --config config/default.yaml --start-from tests/data/tables-other-robot.csv)
    ilcan_cli_test(sim_start_from_excludes_start "--start excludes --start-from"
      sim --config config/default.yaml --start 0,0,0,0,-90,0
      --start-from ${PROJECT_BINARY_DIR}/tables0.csv)
  endif()
  # ilcan-rt's knobs that weaken supervision: only with --simulation, and that only on vcan.
  if(TARGET ilcan-rt)
    function(ilcan_rt_cli_test name regex)
      add_test(NAME cli.rt.${name} COMMAND ilcan-rt --config config/default.yaml
               --tables ${PROJECT_BINARY_DIR}/tables0.csv --trace ${PROJECT_BINARY_DIR}/never.log
               --dry-run ${ARGN} WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
      set_tests_properties(cli.rt.${name} PROPERTIES LABELS "unit;cli" DEPENDS cli.tables_init
                           PASS_REGULAR_EXPRESSION "${regex}")
    endfunction()
    ilcan_rt_cli_test(time_scale_needs_simulation
      "--time-scale 20 weakens the supervision of a real robot; allowed only with --simulation"
      --time-scale 20)
    ilcan_rt_cli_test(max_overruns_zero_needs_simulation "--max-overruns 0 .*only with --simulation"
      --max-overruns 0)
    ilcan_rt_cli_test(simulation_refuses_a_real_bus
      "--simulation: interface 'can0' is not a vcan" --simulation --time-scale 20)
    ilcan_rt_cli_test(simulation_on_vcan_is_accepted
      "configure: SLOW MOTION.*master node 127: heartbeat every 5 ms.*dry run: nothing opened"
      --simulation --time-scale 20 --bus vcan0,vcan1,vcan2)
    ilcan_rt_cli_test(heartbeat_bounded "--heartbeat-ms: expected 0 \\(with --simulation\\) or 10..1000 ms, found 5000"
      --heartbeat-ms 5000)
  endif()
  # Issue 15, reproducers 2-3: an output path equal to an input is refused before anything is
  # read or written (they replaced T_k, the trace, or truncated the log), stdout errors count.
  if(TARGET ilcan-rt)
    add_test(NAME cli.rt.trace_over_tables COMMAND ilcan-rt --config config/default.yaml
             --tables ${PROJECT_BINARY_DIR}/tables0.csv --trace ${PROJECT_BINARY_DIR}/tables0.csv
             --dry-run WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.rt.trace_over_tables PROPERTIES LABELS "unit;cli"
      DEPENDS cli.tables_init PASS_REGULAR_EXPRESSION "--trace .*tables0.csv: is also --tables")
  endif()
  ilcan_cli_test(learn_out_over_tables "--out .*tables0.csv: is also --tables .*would be overwritten"
    learn --trace tests/data/bad.log --tables ${PROJECT_BINARY_DIR}/tables0.csv
    --out ${PROJECT_BINARY_DIR}/./tables0.csv)
  set_tests_properties(cli.learn_out_over_tables PROPERTIES DEPENDS cli.tables_init)
  # On copies in the build tree: a regression must not overwrite the repository's files.
  file(COPY ${CMAKE_CURRENT_SOURCE_DIR}/data/bad.log DESTINATION ${PROJECT_BINARY_DIR}/cli-io)
  ilcan_cli_test(learn_report_over_trace "--report .*cli-io/bad.log: is also --trace"
    learn --trace ${PROJECT_BINARY_DIR}/cli-io/bad.log --tables ${PROJECT_BINARY_DIR}/tables0.csv
    --out ${PROJECT_BINARY_DIR}/never.csv --report ${PROJECT_BINARY_DIR}/cli-io/../cli-io/bad.log)
  set_tests_properties(cli.learn_report_over_trace PROPERTIES DEPENDS cli.tables_init)
  ilcan_cli_test(trace_cat_over_its_input "-o .*cli-io/./bad.log: is also the input"
    trace cat ${PROJECT_BINARY_DIR}/cli-io/bad.log --skip-bad -o ${PROJECT_BINARY_DIR}/cli-io/./bad.log)
  add_test(NAME cli.trace_stats_to_full_disk
    COMMAND sh -c "$<TARGET_FILE:ilcan> trace stats --skip-bad tests/data/bad.log > /dev/full; test $? -eq 1"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli.trace_stats_to_full_disk PROPERTIES LABELS "unit;cli")
  # The study, shortened (two settings, three iterations): schema, determinism, learning helps.
  find_program(ILCAN_SYSTEM_PYTHON /usr/bin/python3)
  if(ILCAN_SYSTEM_PYTHON)
    add_test(NAME study.short COMMAND ${ILCAN_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/study/check_study.py
             $<TARGET_FILE:ilcan> ${PROJECT_BINARY_DIR}/study-short WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(study.short PROPERTIES LABELS "unit;study" TIMEOUT 600)
    # Issue 15, items 4-5: experiment --out written whole, learn's tables+state one file, kills.
    add_test(NAME cli.outputs COMMAND ${ILCAN_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_outputs.py
             $<TARGET_FILE:ilcan> ${PROJECT_BINARY_DIR}/cli-outputs WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.outputs PROPERTIES LABELS "unit;cli" TIMEOUT 600
                         SKIP_REGULAR_EXPRESSION "SKIP full disk")
    # Issue 20, item 3: Vector ASC and PEAK TRC files python-can writes, read as python-can
    # reads them (tests/cli/check_trace_formats.py).
    add_test(NAME cli.trace_formats COMMAND ${ILCAN_SYSTEM_PYTHON}
             ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_trace_formats.py $<TARGET_FILE:ilcan>
             ${PROJECT_BINARY_DIR}/trace-formats WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.trace_formats PROPERTIES LABELS "unit;cli" TIMEOUT 300)
    # Issue 20, item 1: trace report, clean trace clean, each injected defect named.
    add_test(NAME cli.trace_report COMMAND ${ILCAN_SYSTEM_PYTHON}
             ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_trace_report.py $<TARGET_FILE:ilcan>
             ${PROJECT_BINARY_DIR}/trace-report WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.trace_report PROPERTIES LABELS "unit;cli" TIMEOUT 300)
    # Timestamps out of order or extreme (a step back before a bus's first frame crashed the
    # report's bus-load windows; a jump of years sized them to gigabytes), through every trace
    # command: no crash, bounded memory, each step back named with its file and line.
    add_test(NAME cli.trace_time_order COMMAND ${ILCAN_SYSTEM_PYTHON}
             ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_trace_time_order.py $<TARGET_FILE:ilcan>
             ${PROJECT_BINARY_DIR}/trace-time-order WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.trace_time_order PROPERTIES LABELS "unit;cli" TIMEOUT 300)
    # ... and its HTML page in a real headless browser (chromium from scripts/setup.sh; ~12 s,
    # two browser starts: the render check and a screenshot).
    add_test(NAME cli.trace_report_browser COMMAND ${ILCAN_SYSTEM_PYTHON}
             ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_report_browser.py $<TARGET_FILE:ilcan>
             ${PROJECT_BINARY_DIR}/trace-report-browser WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli.trace_report_browser PROPERTIES LABELS "unit;cli" TIMEOUT 300
                         SKIP_REGULAR_EXPRESSION "SKIP: no chromium")
  endif()
endif()

# config/ilcan.dbc: in sync with config/default.yaml, covers every cycle frame, and decodes a
# captured trace (python-can + canmatrix) exactly as `ilcan trace decode` does.
if(ILCAN_BUILD_TESTS AND ILCAN_BUILD_APPS)
  add_test(NAME dbc.canmatrix
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/dbc/check_dbc.py
                   $<TARGET_FILE:ilcan> ${PROJECT_SOURCE_DIR}
                   ${PROJECT_SOURCE_DIR}/examples/robot-1khz.log)
  set_tests_properties(dbc.canmatrix PROPERTIES LABELS "unit;dbc")
endif()
