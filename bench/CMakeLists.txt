# Benchmarks: speed and memory goals live here, not in timed tests. Each prints medians and
# ratios measured side by side in one run; results and commands in docs/BENCHMARKS.md.

# --- bench_sim (lead): simulator throughput against a bare Embree loop on the same rays --------
if(TARGET lts_sim)
  add_executable(bench_sim bench_sim.cpp)
  target_link_libraries(bench_sim PRIVATE lts_sim embree TBB::tbb fmt::fmt lts_warnings)
  target_compile_definitions(bench_sim PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# --- bench_design (optimizer engineer) -----------------------------------------------------------
if(TARGET lts_optimize)
  add_executable(bench_design bench_design.cpp)
  target_link_libraries(bench_design PRIVATE lts_optimize fmt::fmt lts_warnings)
  target_include_directories(bench_design PRIVATE ${PROJECT_SOURCE_DIR}/optimize/src)  # the steps (detail.hpp)
endif()

# --- bench_fidelity (lead): fidelity against error, and the cost of each modelled effect --------
if(TARGET lts_uncertainty)
  add_executable(bench_fidelity bench_fidelity.cpp)
  target_link_libraries(bench_fidelity PRIVATE lts_sim lts_uncertainty TBB::tbb fmt::fmt lts_warnings)
  target_compile_definitions(bench_fidelity PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# --- bench_uncertainty (uncertainty engineer): Monte Carlo trials/s and interval-width convergence
if(TARGET lts_uncertainty AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_uncertainty.cpp)
  add_executable(bench_uncertainty bench_uncertainty.cpp)
  target_link_libraries(bench_uncertainty PRIVATE lts_sim lts_uncertainty TBB::tbb lts_warnings)
  target_compile_definitions(bench_uncertainty PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# --- bench_trade: the design trade, cycle time against ps_z and expanded uncertainty U ----------
if(TARGET lts_optimize AND TARGET lts_uncertainty AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_trade.cpp)
  add_executable(bench_trade bench_trade.cpp)
  target_link_libraries(bench_trade PRIVATE lts_optimize lts_sim lts_uncertainty TBB::tbb fmt::fmt lts_warnings)
  target_compile_definitions(bench_trade PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# --- bench_mesh: the OBJ reader in double against assimp's, and load_mesh with its repairs --------
if(TARGET lts_sim)
  add_executable(bench_mesh bench_mesh.cpp)
  target_include_directories(bench_mesh PRIVATE ${PROJECT_SOURCE_DIR}/sim/src)  # mesh_readers.hpp
  target_link_libraries(bench_mesh PRIVATE lts_sim assimp::assimp fmt::fmt lts_warnings)
  target_compile_definitions(bench_mesh PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# --- bench_cad: STEP import + tessellation (screw.step, component8.step.gz, linkrods.step) -------
if(TARGET lts_sim AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench_cad.cpp)
  add_executable(bench_cad bench_cad.cpp)
  target_link_libraries(bench_cad PRIVATE lts_sim lts_warnings)
endif()

# --- bench_noise_models: none, analytic, physics sigma and the rendered stripe side by side ------
if(TARGET lts_sim)
  add_executable(bench_noise_models bench_noise_models.cpp)
  target_link_libraries(bench_noise_models PRIVATE lts_sim TBB::tbb fmt::fmt lts_warnings)
  # the plain per-point oracle of Simulator::stripe_sigma (tests/sim) and the triangulation it uses
  target_include_directories(bench_noise_models PRIVATE ${PROJECT_SOURCE_DIR}/tests/sim ${PROJECT_SOURCE_DIR}/sim/src)
  target_compile_definitions(bench_noise_models PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# --- bench_speckle: the stripe image's 2D speckle screen against the 1D per-column one -----------
if(TARGET lts_sim)
  add_executable(bench_speckle bench_speckle.cpp)
  target_link_libraries(bench_speckle PRIVATE lts_sim TBB::tbb fmt::fmt lts_warnings)
  target_compile_definitions(bench_speckle PRIVATE LTS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The benches' command lines: CLI11 through the programs' parse (bench_util.hpp includes apps/cli.hpp).
foreach(bench bench_sim bench_fidelity bench_uncertainty bench_trade bench_mesh bench_cad bench_noise_models bench_speckle)
  if(TARGET ${bench})
    target_link_libraries(${bench} PRIVATE CLI11::CLI11)
    target_include_directories(${bench} PRIVATE ${PROJECT_SOURCE_DIR}/apps)
  endif()
endforeach()
