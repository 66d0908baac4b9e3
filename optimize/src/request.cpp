// The request checked before any work, and the devices it names resolved. See design.hpp.
#include <cmath>
#include <string>

#include <fmt/format.h>

#include "detail.hpp"

namespace lts::optimize {

void DesignRequest::check() const {
  const DesignRequest& q = *this;
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(q.pz_mm)) throw RequestError(fmt::format("--pz: must be a positive length in mm (got {})", q.pz_mm));
  if (q.py_mm && !positive(*q.py_mm)) throw RequestError(fmt::format("--py: must be positive (got {})", *q.py_mm));
  if (q.algorithm != "cobyla" && q.algorithm != "bobyqa" && q.algorithm != "direct-l" && q.algorithm != "isres")
    throw RequestError(fmt::format("--nlopt: must be cobyla, bobyqa, direct-l or isres (got \"{}\")", q.algorithm));
  if (q.px_mm && !positive(*q.px_mm)) throw RequestError(fmt::format("--px: must be positive (got {})", *q.px_mm));
  if (!(q.coverage_min >= 0 && q.coverage_min <= 1))
    throw RequestError(fmt::format("--coverage: must be in [0, 1] (got {})", q.coverage_min));
  if (q.top < 1) throw RequestError(fmt::format("--top: must be >= 1 (got {})", q.top));
  if (!(q.tilt_min_deg > 0 && q.tilt_min_deg < 90))
    throw RequestError(fmt::format("--tilt-min: must be in (0, 90) deg (got {})", q.tilt_min_deg));
  if (!(q.tilt_max_deg > q.tilt_min_deg && q.tilt_max_deg < 90))
    throw RequestError(fmt::format("--tilt-max: must be above --tilt-min ({}) and below 90 deg (got {})",
                                   q.tilt_min_deg, q.tilt_max_deg));
  if (!(q.standoff_min_mm >= 0 && std::isfinite(q.standoff_min_mm)))
    throw RequestError(fmt::format("--standoff-min: must be >= 0 mm (got {})", q.standoff_min_mm));
  if (!(q.standoff_max_mm > q.standoff_min_mm && std::isfinite(q.standoff_max_mm)))
    throw RequestError(fmt::format("--standoff-max: must be above --standoff-min ({} mm) (got {})", q.standoff_min_mm,
                                   q.standoff_max_mm));
  if (!(q.view_max_deg > 0 && q.view_max_deg <= 90))
    throw RequestError(fmt::format("--view-max-deg: must be in (0, 90] (got {})", q.view_max_deg));
  if (!(q.incidence_max_deg > 0 && q.incidence_max_deg <= 90))
    throw RequestError(fmt::format("--incidence-max-deg: must be in (0, 90] (got {})", q.incidence_max_deg));
  if (!(q.envelope_mm.allFinite() && (q.envelope_mm.minCoeff() > 0 || q.envelope_mm.isZero())))
    throw RequestError("--envelope-mm: give three positive sizes x y z (or 0 0 0: no envelope)");
  if (!(q.quantile >= 0.5 && q.quantile <= 1))
    throw RequestError(fmt::format("--quantile: must be in [0.5, 1] (got {})", q.quantile));
  if (q.ps_surface_mm && !positive(*q.ps_surface_mm))
    throw RequestError(fmt::format("--ps-surface: must be positive (got {})", *q.ps_surface_mm));
  if (q.per_camera < 0) throw RequestError(fmt::format("--per-camera: must be >= 0 (got {})", q.per_camera));
  if (q.coverage_target.empty()) throw RequestError("--target: must not be empty");
  if (q.sigma_z_mm && !positive(*q.sigma_z_mm))
    throw RequestError(fmt::format("--sigma-z: must be a positive length in mm (got {})", *q.sigma_z_mm));
  if (q.f_number && !positive(*q.f_number))
    throw RequestError(fmt::format("--f-number: must be positive (got {})", *q.f_number));
  if (q.snr && !positive(*q.snr)) throw RequestError(fmt::format("--snr: must be positive (got {})", *q.snr));
  if (!(q.speckle_contrast >= 0 && q.speckle_contrast <= 1))
    throw RequestError(fmt::format("--speckle-contrast: must be in [0, 1] (got {})", q.speckle_contrast));
  if (q.orient != "auto" && q.orient != "as-is" && q.orient != "rotate")
    throw RequestError(fmt::format("--orient: must be auto, as-is or rotate (got \"{}\")", q.orient));
}

void DesignRequest::check(const catalog::Catalog& devices) const {
  check();
  (void)resolve_devices(devices, *this);
  (void)enumerate_pairs(devices, *this);  // unknown camera and lens IDs, unknown vendors
}

Devices resolve_devices(const catalog::Catalog& devices, const DesignRequest& q) {
  Devices d;
  if (!q.laser_id.empty()) {
    try {
      d.lasers.push_back(&devices.laser(q.laser_id));
    } catch (const catalog::UnknownIdError& e) {
      throw RequestError(std::string("--laser: ") + e.what());
    }
  } else {
    // Every catalogue laser is a candidate; choose_laser fits one to each pair (DESIGN.md
    // "Choosing the laser").
    for (const auto& l : devices.lasers()) d.lasers.push_back(&l);
    if (d.lasers.empty()) d.lasers.push_back(nullptr);  // no laser in the catalogue: no light budget
  }
  if (!q.axis_id.empty()) {
    try {
      d.axes.push_back(&devices.axis(q.axis_id));
    } catch (const catalog::UnknownIdError& e) {
      throw RequestError(std::string("--axis: ") + e.what());
    }
    if (d.axes[0]->kind != catalog::AxisKind::linear && d.axes[0]->kind != catalog::AxisKind::conveyor)
      throw RequestError(fmt::format("--axis: '{}' is a {} axis; lts-design plans linear passes",
                                     q.axis_id, catalog::to_string(d.axes[0]->kind)));
  } else {
    for (const auto& a : devices.axes())
      if (a.kind == catalog::AxisKind::linear || a.kind == catalog::AxisKind::conveyor) d.axes.push_back(&a);
    if (d.axes.empty()) d.axes.push_back(nullptr);  // no axis in the catalogue: speed unlimited
  }
  return d;
}

}  // namespace lts::optimize
