// Tests of lts/calc/optics.hpp and of the solver with the focused thin lens (DESIGN.md "Optics and
// sensor physics beyond the pinhole"): principal distance, magnification, coverage, the minimum
// object distance, depth of field and the Scheimpflug tilt, against hand calculations and an
// independent trace of the thin lens in the test.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "lts/calc/design.hpp"
#include "paper_example.hpp"
#include "lts/calc/optics.hpp"

using namespace lts::calc;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

DesignKnowns focused_example() { return lts::test::paper_example(LensModel::thin_lens); }

using lts::test::error_input;

// An independent thin lens in 2D, lens at the origin, optical axis +z: the image of (y, z) by the
// Gaussian equation 1/f = 1/z + 1/z' and the lateral magnification -z'/z.
struct Image2 {
  double y, z;
};
Image2 thin_lens_image(double y, double z, double f) {
  const double zi = 1.0 / (1.0 / f - 1.0 / z);
  return {-y * zi / z, zi};
}

}  // namespace

// Hand calculation (DESIGN.md "Optics"): b = 50 * 150 / 100 = 75 mm, m = 0.5;
//   alpha_H = 2 atan(4.4 / 75) = 6.715008 deg, alpha_V = 2 atan(3.3 / 75) = 5.038779 deg;
//   COV_X = 8.8 * 100 / 50 = 17.6 mm, PS_X = 17.6 / 1280 = 0.01375 mm;
//   COV_V = 6.6 * 2 = 13.2 mm, PS_V = 13.2 / 1024 = 0.012890625 mm;
//   COV_Y = 13.2 cos 30 = 11.431535 mm; triangulation PS_Z = PS_V / sin 30 = 0.02578125 mm.
TEST_CASE("paper example, focused thin lens: golden values") {
  const DesignResult r = solve(focused_example());
  CHECK(r.lens == LensModel::thin_lens);
  CHECK(r.b_mm == doctest::Approx(75).epsilon(1e-14).scale(0));
  CHECK(r.magnification == doctest::Approx(0.5).epsilon(1e-14).scale(0));
  CHECK(r.alpha_h_deg == doctest::Approx(6.715008).epsilon(1e-7).scale(0));
  CHECK(r.alpha_v_deg == doctest::Approx(5.038779).epsilon(1e-7).scale(0));
  CHECK(r.cov_x_mm == doctest::Approx(17.6).epsilon(1e-12).scale(0));
  CHECK(r.ps_x_mm == doctest::Approx(0.01375).epsilon(1e-12).scale(0));
  CHECK(r.cov_v_mm == doctest::Approx(13.2).epsilon(1e-12).scale(0));
  CHECK(r.ps_v_mm == doctest::Approx(0.012890625).epsilon(1e-12).scale(0));
  CHECK(r.cov_y_mm == doctest::Approx(11.431535).epsilon(1e-7).scale(0));
  CHECK(r.ps_z_mm == doctest::Approx(0.02578125).epsilon(1e-12).scale(0));
  // The pinhole (the paper's printed formulas) gives 26.4 mm: 1.5 x.
  DesignKnowns p = focused_example();
  p.lens = LensModel::pinhole;
  CHECK(solve(p).cov_x_mm == doctest::Approx(26.4).epsilon(1e-12).scale(0));
  CHECK(solve(p).b_mm == 50.0);
}

TEST_CASE("thin lens: closed forms and the Gaussian lens equation") {
  CHECK(image_distance_mm(50, 150) == doctest::Approx(75).epsilon(1e-15).scale(0));
  CHECK(magnification(50, 150) == doctest::Approx(0.5).epsilon(1e-15).scale(0));
  CHECK(standoff_for_field_mm(17.6, 8.8, 50) == doctest::Approx(150).epsilon(1e-15).scale(0));
  CHECK(footprint_mm(0.0055, 35, 334) == doctest::Approx(0.0055 * 299 / 35).epsilon(1e-15).scale(0));
  for (double f : {4.0, 16.0, 50.0, 200.0})
    for (double d : {1.01 * f, 2 * f, 10 * f, 1000 * f}) {
      const double b = image_distance_mm(f, d);
      CHECK(1 / d + 1 / b == doctest::Approx(1 / f).epsilon(1e-13).scale(0));          // Gaussian equation
      CHECK(thin_lens_image(1.0, d, f).y == doctest::Approx(-magnification(f, d)).epsilon(1e-12).scale(0));
    }
}

TEST_CASE("working F-number: N (1 + m) at the focus, by hand and from the traced image-side cone") {
  // Hand calculation: f 16 mm focused at 320 mm (the plate's camera, examples/plate_flatness.toml):
  // m = 16 / (320 - 16) = 16 / 304 = 0.0526316, N_w = 8 x 320 / 304 = 8.4210526 at N 8,
  // 1.4 x 320 / 304 = 1.4736842 at the lens' widest N 1.4; the paper's f 50 at 150: m 0.5, N_w 12.
  CHECK(working_f_number(8, magnification(16, 320)) == doctest::Approx(8.4210526315789474).epsilon(1e-14).scale(0));
  CHECK(working_f_number(1.4, 16.0 / 304.0) == doctest::Approx(1.4736842105263158).epsilon(1e-14).scale(0));
  CHECK(working_f_number(8, magnification(50, 150)) == doctest::Approx(12).epsilon(1e-14).scale(0));
  CHECK(working_f_number(2.8, 0) == 2.8);  // focused at infinity: the lens' F-number
  // The image-side cone: the marginal ray from the axial point at d through the pupil's edge
  // (radius f / 2N) meets the axis at the image, z' = thin_lens_image(...).z (traced above); its
  // slope's half-angle u' has 1 / (2 tan u') = N z' / f, the paraxial working F-number.
  for (double f : {8.0, 16.0, 50.0})
    for (double d : {1.5 * f, 20.0 * f, 300.0 * f})
      for (double n : {1.4, 4.0, 16.0}) {
        const double zi = thin_lens_image(0.0, d, f).z, tan_u = (f / (2 * n)) / zi;
        CHECK(working_f_number(n, magnification(f, d)) == doctest::Approx(1 / (2 * tan_u)).epsilon(1e-12).scale(0));
      }
  CHECK_THROWS_AS(working_f_number(0, 0.1), std::invalid_argument);
  CHECK_THROWS_AS(working_f_number(8, -0.1), std::invalid_argument);
  CHECK_THROWS_AS(working_f_number(8, std::nan("")), std::invalid_argument);
}

TEST_CASE("solver, thin lens: alternative knowns give the same design") {
  const DesignResult ref = solve(focused_example());
  DesignKnowns k = focused_example();
  k.d_mm.reset();
  k.fov_x_mm = 17.6;  // d = f (1 + fov / s) = 50 * 3 = 150
  CHECK(solve(k).d_mm == doctest::Approx(150).epsilon(1e-12).scale(0));
  k.f_mm.reset();
  k.d_mm = 150;  // f = s d / (fov + s) = 8.8 * 150 / 26.4 = 50
  CHECK(solve(k).f_mm == doctest::Approx(50).epsilon(1e-12).scale(0));
  k.f_mm = 50;  // all three, consistent
  CHECK(solve(k).ps_z_mm == doctest::Approx(ref.ps_z_mm).epsilon(1e-12).scale(0));
  k.fov_x_mm = 26.4;  // the pinhole's field conflicts with the focused lens
  CHECK(error_input(k) == "fov_x_mm");
  // From (f, beta, pz): d = f (1 + PS_V / pitch_V); from (d, beta, pz): f = d pitch / (PS_V + pitch).
  k = focused_example();
  k.d_mm.reset();
  k.pz_mm = ref.ps_z_mm;
  CHECK(solve(k).d_mm == doctest::Approx(150).epsilon(1e-12).scale(0));
  k = focused_example();
  k.f_mm.reset();
  k.pz_mm = ref.ps_z_mm;
  CHECK(solve(k).f_mm == doctest::Approx(50).epsilon(1e-12).scale(0));
}

// pitch_V = 6.6 / 1024 = 0.0064453125 mm. PS_V = pitch (d - f) / f <= pz = 0.01 needs
// d <= 50 (1 + 0.01 / pitch) = 127.576 mm, or f >= pitch d / (pz + pitch) = 58.7886 mm.
TEST_CASE("solver, thin lens: infeasible pz, d <= f and the minimum object distance") {
  DesignKnowns k = focused_example();
  k.beta_deg.reset();
  k.pz_mm = 0.01;
  std::string msg;
  CHECK(error_input(k, &msg) == "pz_mm");
  CHECK(msg.find("d_mm <= 127.576") != std::string::npos);
  CHECK(msg.find("f_mm >= 58.7886") != std::string::npos);
  k.d_mm = 50 * (1 + 0.01 / 0.0064453125);  // exactly the limit: beta = 90 deg
  CHECK(solve(k).beta_deg == doctest::Approx(90).epsilon(1e-7).scale(0));

  k = focused_example();
  k.d_mm = 50;  // at f: focused at infinity behind the lens, no real image of the target
  CHECK(error_input(k, &msg) == "d_mm");
  CHECK(msg.find("farther than f") != std::string::npos);
  k.d_mm = 30;
  CHECK(error_input(k) == "d_mm");
  k.lens = LensModel::pinhole;  // the paper's pinhole has no such limit
  CHECK(error_input(k) == "");

  k = focused_example();
  k.mod_mm = 200;
  CHECK(error_input(k, &msg) == "d_mm");
  CHECK(msg.find("minimum object distance 200") != std::string::npos);
  k.mod_mm = 150;  // at the MOD is allowed
  CHECK(error_input(k) == "");
  k.mod_mm = 200;
  k.d_mm.reset();
  k.fov_x_mm = 17.6;  // d follows from the field: the error names the field
  CHECK(error_input(k) == "fov_x_mm");
}

// Hand calculation: N = 8, f = 50, d = 150.
//   c = 6.875 um: near = 150 * 2500 / (2500 + 8 * 0.006875 * 100) = 149.670724 mm,
//                 far  = 150 * 2500 / (2500 - 5.5) = 150.330728 mm;
//   c = 6.4453125 um (the default: the smaller pixel pitch): 149.691262 / 150.310014 mm.
//   hyperfocal: far is infinite once N c (d - f) >= f^2, d >= f + f^2 / (N c).
TEST_CASE("depth of field: closed form, the blur circle at its limits, the hyperfocal distance") {
  CHECK(dof_near_mm(150, 50, 8, 0.006875) == doctest::Approx(149.670724).epsilon(1e-8).scale(0));
  CHECK(dof_far_mm(150, 50, 8, 0.006875) == doctest::Approx(150.330728).epsilon(1e-8).scale(0));
  const DesignResult r = solve(focused_example());
  CHECK(r.f_number == kDefaultFNumber);
  CHECK(r.coc_um == doctest::Approx(6.4453125).epsilon(1e-14).scale(0));
  CHECK(r.dof_near_mm == doctest::Approx(149.691262).epsilon(1e-8).scale(0));
  REQUIRE(r.dof_far_mm);
  CHECK(*r.dof_far_mm == doctest::Approx(150.310014).epsilon(1e-8).scale(0));
  // Independent: the blur circle at near and far, traced through the thin lens (aperture f / N,
  // sensor at b(d)), is c.
  for (double z : {r.dof_near_mm, *r.dof_far_mm}) {
    const double b_d = thin_lens_image(0, 150, 50).z, b_z = thin_lens_image(0, z, 50).z;
    const double traced = (50.0 / 8) * std::abs(b_z - b_d) / b_z;
    CHECK(traced == doctest::Approx(0.0064453125).epsilon(1e-9).scale(0));
    CHECK(blur_circle_mm(z, 150, 50, 8) == doctest::Approx(traced).epsilon(1e-12).scale(0));
  }
  CHECK(blur_circle_mm(150, 150, 50, 8) == 0.0);
  const double hyper = 50 + 2500 / (8 * 0.006875);
  CHECK(std::isfinite(dof_far_mm(hyper * 0.999, 50, 8, 0.006875)));
  CHECK(std::isinf(dof_far_mm(hyper * 1.001, 50, 8, 0.006875)));
  DesignKnowns k = focused_example();
  k.coc_um = 6.875;
  k.d_mm = hyper * 1.001;
  const DesignResult h = solve(k);
  CHECK_FALSE(h.dof_far_mm);  // infinite: no value
  CHECK(h.dof_near_mm == doctest::Approx(dof_near_mm(hyper * 1.001, 50, 8, 0.006875)).epsilon(1e-14).scale(0));
  // A larger F-number gives more depth.
  k = focused_example();
  k.f_number = 16;
  const DesignResult n16 = solve(k);
  CHECK(n16.dof_near_mm < r.dof_near_mm);
  CHECK(*n16.dof_far_mm > *r.dof_far_mm);
}

TEST_CASE("solver: the F-number within the lens' range, a positive circle of confusion") {
  DesignKnowns k = focused_example();
  k.f_number_min = 1.4;
  k.f_number_max = 16;
  k.f_number = 1.4;
  CHECK(error_input(k) == "");
  k.f_number = 22;
  std::string msg;
  CHECK(error_input(k, &msg) == "f_number");
  CHECK(msg.find("F1.4 to F16") != std::string::npos);
  k.f_number = 1.0;
  CHECK(error_input(k) == "f_number");
  k.f_number = 0;
  CHECK(error_input(k) == "f_number");
  k.f_number = 8;
  k.coc_um = -1;
  CHECK(error_input(k) == "coc_um");
}

// The image of a plane through a thin lens is a plane (Scheimpflug): trace two points of the laser
// plane (through the working point on the axis at d, at beta to the axis) and measure the image
// plane's tilt from the sensor plane (normal to the axis).
TEST_CASE("Scheimpflug tilt: atan(m / tan beta) against a traced thin lens") {
  CHECK(scheimpflug_tilt_deg(0.5, 30) == doctest::Approx(40.893395).epsilon(1e-8).scale(0));  // DESIGN.md
  CHECK(solve(focused_example()).scheimpflug_deg == doctest::Approx(40.893395).epsilon(1e-8).scale(0));
  for (double f : {16.0, 50.0})
    for (double d : {2.5 * f, 8 * f, 40 * f})
      for (double beta : {10.0, 30.0, 60.0, 85.0}) {
        const double s = 0.05 * d;  // along the laser plane from the working point
        const Image2 a = thin_lens_image(s * std::sin(beta * kDeg), d + s * std::cos(beta * kDeg), f);
        const Image2 b = thin_lens_image(-s * std::sin(beta * kDeg), d - s * std::cos(beta * kDeg), f);
        const double traced = std::atan(std::abs(a.z - b.z) / std::abs(a.y - b.y)) / kDeg;
        CAPTURE(f);
        CAPTURE(d);
        CAPTURE(beta);
        CHECK(scheimpflug_tilt_deg(magnification(f, d), beta) == doctest::Approx(traced).epsilon(1e-9).scale(0));
      }
  DesignKnowns k = focused_example();
  k.beta_deg = 90;  // the camera square to the plane: no tilt
  CHECK(solve(k).scheimpflug_deg == 0.0);
}
