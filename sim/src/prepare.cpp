#include <chrono>
#include <cmath>

#include "lts/sim/simulator.hpp"

namespace lts::sim {

Eigen::Matrix3d rotation_xyz_deg(const Eigen::Vector3d& r_deg) {
  constexpr double k = M_PI / 180.0;
  return (Eigen::AngleAxisd(r_deg.z() * k, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(r_deg.y() * k, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r_deg.x() * k, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Isometry3d placement_transform(const Placement& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = p.translate_mm;
  T.linear() = rotation_xyz_deg(p.rotate_deg);
  return T;
}

PreparedScene prepare_scene(const Scene& scene, int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  PreparedScene out;
  PartUnits units = scene.part_units;
  // A CAD part tessellated at a quarter of the asked height resolution unless the scene says.
  if (units.deflection_mm == 0 && scene.requirements.pz_mm > 0) units.deflection_mm = scene.requirements.pz_mm / 4;
  // The deflection is meant in the scaled part (DESIGN.md "CAD import and units"): the file's at
  // deflection / scale, for a scale per axis its largest.
  units.deflection_mm /= scene.part.scale.cwiseAbs().maxCoeff();
  const Mesh part = load_part(scene.part_mesh, units, &out.part_report);
  std::vector<Mesh> fixtures;
  for (const auto& f : scene.fixtures) {
    PartUnits fixture_units = f.units;
    fixture_units.deflection_mm /= f.placement.scale.cwiseAbs().maxCoeff();  // as the part's
    Mesh m = load_part(f.mesh, fixture_units);
    const Eigen::Isometry3d T = placement_transform(f.placement);
    for (auto& v : m.vertices_mm) v = T * f.placement.scale.cwiseProduct(v);
    fixtures.push_back(std::move(m));
  }
  out.load_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  try {
    out.simulator = std::make_unique<Simulator>(part, scene.part, fixtures, scene.coverage, threads);
  } catch (const InputError& e) {
    // "[section] key: ..." from the simulator's checks of scene values: name the scene file.
    if (e.what()[0] != '[' || scene.file.empty()) throw;
    throw InputError(scene.file.string() + ": " + e.what());
  }
  ScanSetup setup = scan_setup(scene, *out.simulator);
  out.cameras = std::move(setup.cameras);
  out.laser = setup.laser;
  out.trajectory = std::move(setup.trajectory);
  return out;
}

ScanSetup scan_setup(const Scene& scene, const Simulator& simulator) {
  ScanSetup s;
  for (const auto& c : scene.cameras) s.cameras.push_back(make_camera(c, scene.laser.wavelength_nm));
  s.laser = make_laser(scene.laser);
  s.trajectory = make_trajectory(scene.motion, simulator.table_bounds());
  return s;
}

}  // namespace lts::sim
