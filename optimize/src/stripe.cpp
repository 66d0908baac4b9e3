// The stripe's noise of a design at its working point (design.hpp stripe_figures; DESIGN.md
// "Stripe noise from physics"), with calc/stripe_noise.hpp's closed forms.
#include "lts/calc/design.hpp"
#include "lts/calc/optics.hpp"
#include "lts/optimize/design.hpp"

namespace lts::optimize {

calc::WorkingPointNoise stripe_figures(const Pair& pair, const Design& design, const catalog::Laser* laser,
                                       double ps_z_mm, const DesignRequest& q, const PartInfo& part) {
  const catalog::Camera& cam = *pair.camera;
  const catalog::Lens& lens = *pair.lens;
  calc::WorkingPointNoiseInputs in;
  in.f_mm = lens.f_mm;
  in.d_mm = design.standoff_mm;
  in.beta_deg = design.tilt_deg;
  // The pixel footprint at the standoff, as the sizing (paper eq. 16 / VRes, the focused thin lens).
  in.ps_v_mm = calc::footprint_mm(cam.pixel_um * 1e-3, lens.f_mm, design.standoff_mm);
  in.pixel_um = cam.pixel_um;  // the lens' diffraction blur of the line in these pixels
  in.ps_z_mm = ps_z_mm;
  in.f_number = q.f_number ? *q.f_number : choose_aperture(design, pair, part).f_number;  // the design's N
  in.speckle_contrast = q.speckle_contrast;
  in.detector = q.peak;
  if (laser) {
    in.wavelength_nm = laser->wavelength_nm;
    // the width at the laser's height above the working point (the datasheet's table, if any)
    in.line_width_mm = calc::line_width_at_mm(laser->line_width_mm, laser->line_width_vs_distance,
                                              design.laser_height_mm > 0 ? design.laser_height_mm : laser->working_distance_mm);
  }
  calc::WellFillBudget budget;
  if (cam.full_well_e) budget.full_well_e = *cam.full_well_e;
  if (cam.read_noise_e) budget.read_noise_e = *cam.read_noise_e;
  // a given snr: white noise at it; else the budget's shot and read noise (calc::PeakNoise)
  const calc::PeakNoise pn = q.snr ? calc::PeakNoise{*q.snr, 0.0} : calc::peak_noise_from_light_budget(budget);
  in.snr = pn.snr;
  in.shot_fraction = pn.shot_fraction;
  return calc::working_point_noise(in);
}

}  // namespace lts::optimize
