include(GoogleTest)

# hsure_test(NAME [TORCH] [PYTHON] [EXES exe...] LIBS lib...): one test file
# per module; TORCH reuses the shared precompiled header; EXES are the
# executables an end-to-end test runs, passed to it as HSURE_<NAME>_EXE paths.
# ctest labels: unit (no executables) or e2e, and python when a test runs a
# reference script (ctest -L unit, -LE python, ...).
function(hsure_test name)
  cmake_parse_arguments(ARG "TORCH;PYTHON" "" "EXES;LIBS" ${ARGN})
  set(labels unit)
  if(ARG_EXES)
    set(labels e2e)
  endif()
  if(ARG_PYTHON)
    list(APPEND labels python)
  endif()
  add_executable(${name} ${name}.cpp)
  target_compile_options(${name} PRIVATE ${HSURE_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  if(ARG_TORCH)
    hsure_use_torch(${name})
  endif()
  foreach(exe ${ARG_EXES})
    string(REPLACE "hsure-" "" short ${exe})
    string(TOUPPER ${short} short)
    target_compile_definitions(${name} PRIVATE HSURE_${short}_EXE="$<TARGET_FILE:${exe}>")
    add_dependencies(${name} ${exe})
  endforeach()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS "${labels}")
endfunction()

add_compile_definitions(HSURE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The reference scripts need Debian's interpreter (torch 1.13, h5py, numpy);
# the first python3 on PATH may be another, so it is the default here.
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "interpreter of the test oracles (Debian's python3 with torch, h5py, numpy)")
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_compile_definitions(HSURE_PYTHON="${Python3_EXECUTABLE}")
hsure_test(test_pattern LIBS hsure_fpp)
hsure_test(test_design LIBS hsure_fpp hsure_data)
hsure_test(test_psp LIBS hsure_fpp)
hsure_test(test_tpu LIBS hsure_fpp)
hsure_test(test_uncertainty LIBS hsure_fpp)
hsure_test(test_ftp LIBS hsure_fpp hsure_data)
hsure_test(test_calibration LIBS hsure_fpp)
hsure_test(test_calib LIBS hsure_calib hsure_data EXES hsure-data hsure-calib)
hsure_test(test_your_rig PYTHON LIBS hsure_util EXES hsure-data hsure-calib hsure-train hsure-infer hsure-eval)
hsure_test(test_triangulation LIBS hsure_fpp)
hsure_test(test_io PYTHON LIBS hsure_fpp hsure_data)
hsure_test(test_cli PYTHON LIBS hsure_fpp hsure_data EXES hsure-data hsure-infer)
hsure_test(test_simulator LIBS hsure_data)
hsure_test(test_dataset PYTHON LIBS hsure_data hsure_fuzz_h5)
hsure_test(test_metrics LIBS hsure_evaluate)
hsure_test(test_torch_dataset TORCH LIBS hsure_data_torch)
hsure_test(test_model PYTHON TORCH LIBS hsure_model)
hsure_test(test_train PYTHON TORCH LIBS hsure_train hsure_fpp)
hsure_test(test_distributed TORCH LIBS hsure_train_core)
hsure_test(test_train_cli TORCH LIBS hsure_train EXES hsure-data hsure-train)
hsure_test(test_infer TORCH LIBS hsure_infer)
hsure_test(test_infer_cli PYTHON LIBS hsure_util hsure_measure EXES hsure-data hsure-train hsure-infer hsure-eval)
# The fault suite (docs/reliability.md): hostile inputs, same-path outputs, full disks, concurrent writers.
hsure_test(test_faults LIBS hsure_data EXES hsure-data hsure-train hsure-infer hsure-eval)

# Fuzz harnesses (tests/fuzz, docs/reliability.md): every run replays the
# corpus the fuzzers have kept through the same harnesses built normally;
# scripts/faults.sh --long builds them with clang's libFuzzer (HSURE_FUZZ) and
# fuzzes for a bounded time.
option(HSURE_FUZZ "build the libFuzzer harnesses (clang; with -DHSURE_SANITIZE=address,undefined)" OFF)
add_library(hsure_fuzz_h5 STATIC fuzz/h5_fuzz_file.cpp)
target_link_libraries(hsure_fuzz_h5 PUBLIC hsure_data)
set(HSURE_FUZZ_LIBS_dataset hsure_data)
set(HSURE_FUZZ_LIBS_prediction hsure_evaluate)
set(HSURE_FUZZ_LIBS_files hsure_data)
foreach(harness dataset prediction files)
  add_executable(replay_${harness} fuzz/fuzz_${harness}.cpp fuzz/replay_main.cpp)
  target_compile_options(replay_${harness} PRIVATE ${HSURE_WARNINGS})
  target_link_libraries(replay_${harness} PRIVATE hsure_fuzz_h5 ${HSURE_FUZZ_LIBS_${harness}})
  add_test(NAME fuzz_corpus_${harness} COMMAND replay_${harness} ${PROJECT_SOURCE_DIR}/tests/fuzz/corpus/${harness})
  set_tests_properties(fuzz_corpus_${harness} PROPERTIES LABELS "unit;fuzz")
  if(HSURE_FUZZ)
    add_executable(fuzz_${harness} fuzz/fuzz_${harness}.cpp)
    target_link_libraries(fuzz_${harness} PRIVATE hsure_fuzz_h5 ${HSURE_FUZZ_LIBS_${harness}})
    target_compile_options(fuzz_${harness} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${harness} PRIVATE -fsanitize=fuzzer)
  endif()
endforeach()
if(HSURE_FUZZ)
  # Coverage feedback from our libraries too, not only from the harnesses.
  foreach(lib hsure_util hsure_files hsure_fpp hsure_data hsure_measure hsure_eval hsure_evaluate hsure_fuzz_h5)
    if(TARGET ${lib})
      target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
    endif()
  endforeach()
endif()

# The build uses only files from packages scripts/setup.sh installs, and the
# check catches a package dropped from its list.
add_test(NAME check_packages COMMAND ${PROJECT_SOURCE_DIR}/tests/check_packages_test.sh ${PROJECT_BINARY_DIR})

# The scripts' one way to keep, continue or train a run (scripts/run_state.sh).
add_test(NAME run_state COMMAND ${PROJECT_SOURCE_DIR}/tests/run_state_test.sh)

# Dependency edges: the evaluation, the data tool and the physics tests link
# no LibTorch (hsure-infer must, so that the check itself is seen to work),
# and nothing outside src/train includes a training header.
add_test(NAME edges_no_libtorch COMMAND sh -c [[
  ldd "$1" | grep -q libtorch || { echo "control: $1 should link LibTorch"; exit 1; }
  shift
  for e in "$@"; do
    if ldd "$e" | grep libtorch; then echo "$e links LibTorch"; exit 1; fi
  done
  echo "no LibTorch in: $*"]] sh $<TARGET_FILE:hsure-infer> $<TARGET_FILE:hsure-eval> $<TARGET_FILE:hsure-data>
  $<TARGET_FILE:hsure-calib> $<TARGET_FILE:test_psp> $<TARGET_FILE:test_faults>)
add_test(NAME edges_no_training_headers WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} COMMAND sh -c [[
  if grep -rn '#include "train/' src/util src/fpp src/data src/calib src/model src/infer src/eval; then
    echo "training headers included outside src/train"; exit 1
  fi]])

# Every flag the documentation (docs/*.md, README.md) shows for a tool is one
# its parser knows (each tool's --help).
add_test(NAME docs_flags COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/docs_flags.py
  ${PROJECT_SOURCE_DIR}/docs hsure-data=$<TARGET_FILE:hsure-data> hsure-train=$<TARGET_FILE:hsure-train>
  hsure-infer=$<TARGET_FILE:hsure-infer> hsure-eval=$<TARGET_FILE:hsure-eval> hsure-calib=$<TARGET_FILE:hsure-calib>)

# The C++ sources follow .clang-format (clang-format-14 is in the setup list).
add_test(NAME format_clean WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} COMMAND sh -c [[
  command -v clang-format-14 > /dev/null || { echo "clang-format-14 is missing: run scripts/setup.sh"; exit 1; }
  find src tests bench gpu \( -name '*.cpp' -o -name '*.h' \) -print0 | xargs -0 clang-format-14 --dry-run --Werror
  ]])
set_tests_properties(check_packages edges_no_libtorch edges_no_training_headers format_clean PROPERTIES LABELS unit)
set_tests_properties(docs_flags PROPERTIES LABELS "e2e;python")
