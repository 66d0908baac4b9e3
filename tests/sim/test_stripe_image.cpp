// Tests of sim/stripe_image.hpp: the counter-based Poisson deviate, the rendered column's mean,
// saturation and quantisation, and a column's profile (width, light budget) by hand on the plate.
#include "lts/sim/stripe_image.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "scan_fixture.hpp"

namespace {
double phi(double x) { return 0.5 * std::erfc(-x / std::numbers::sqrt2); }
}  // namespace

TEST_CASE("Poisson deviates: mean and variance mu, by inversion and by the normal approximation") {
  // N draws: the mean's standard error is sqrt(mu / N), the variance's about mu sqrt(2 / N) (plus
  // the excess kurtosis term 1/mu, small here); 4 standard errors.
  constexpr int N = 40000;
  for (double mu : {0.7, 5.0, 25.0, 31.9, 32.0, 400.0}) {
    double s = 0, s2 = 0;
    for (int i = 0; i < N; ++i) {
      const double x = lts::sim::poisson_deviate(mu, 99, static_cast<std::uint64_t>(i));
      CHECK(x == std::round(x));
      s += x, s2 += x * x;
    }
    const double mean = s / N, var = s2 / N - mean * mean;
    CAPTURE(mu);
    CHECK(std::abs(mean - mu) < 4 * std::sqrt(mu / N));
    CHECK(std::abs(var - mu) < 4 * mu * std::sqrt((2 + 1 / mu) / N) + 0.1);  // + 1/12: the rounding above 32
  }
  CHECK(lts::sim::poisson_deviate(0, 1, 1) == 0);
}

TEST_CASE("a rendered column: its mean is the pixel integral, saturation clips at the full well") {
  lts::sim::StripeCamera s;
  s.full_well_e = 20000;
  s.read_noise_e = 3;
  s.bit_depth = 12;
  lts::sim::ColumnProfile p;
  p.v_px = 10.3;
  p.sigma_px = 1.2;
  p.peak_e = 5000;
  const lts::sim::RowWindow w{0, 21};
  const double gain = (4096 - 1) / 20000.0;  // DN per e
  std::vector<double> sum(21, 0.0), col(21);
  constexpr int N = 4000;
  for (int t = 0; t < N; ++t) {
    lts::sim::render_column(p, s, w, 7, static_cast<std::uint64_t>(t), col);
    for (int j = 0; j < 21; ++j) sum[j] += col[j];
  }
  for (int j = 7; j <= 13; ++j) {
    // I_j = peak sqrt(2 pi) sigma (Phi((j + 1/2 - v) / sigma) - Phi((j - 1/2 - v) / sigma)).
    const double I = 5000 * std::sqrt(2 * std::numbers::pi) * 1.2 *
                     (phi((j + 0.5 - 10.3) / 1.2) - phi((j - 0.5 - 10.3) / 1.2));
    CAPTURE(j);
    // The mean in DN within 4 standard errors (shot + read noise) plus half a DN of rounding.
    CHECK(std::abs(sum[j] / N - gain * I) < 4 * gain * std::sqrt((I + 9) / N) + 0.5);
  }
  // Far beyond the full well: the line's centre pixels read 2^12 - 1.
  p.peak_e = 1e6;
  lts::sim::render_column(p, s, w, 7, 0, col);
  CHECK(col[10] == 4095);
  CHECK(col[11] == 4095);
  // Nothing but read noise far from the line, clipped at 0: small non-negative integers.
  for (int j : {0, 1, 20}) {
    CHECK(col[j] >= 0);
    CHECK(col[j] == std::round(col[j]));
    CHECK(col[j] < 5);
  }
}

TEST_CASE("a column's profile on the plate: projected width and light budget by hand") {
  // The paper's example camera (f = 50 mm, 6.875 um, standoff 300 mm, tilt 30 deg) over the plate's
  // top at Z = 10, laser at Z = 400 (range 390 mm), no catalogue devices: the documented defaults
  // (10 mW, 660 nm, 0.1 mm line, N = 4, QE 0.5, reflectance 0.5, 100 us).
  const auto scene = lts::test::scene_from(lts::test::plate_scene(300, 30));
  auto run = lts::test::run_scene(scene);
  const auto& P = run.prepared;
  const lts::sim::StripeSpec spec = lts::sim::stripe_spec(scene, lts::catalog::Catalog::builtin());
  REQUIRE(spec.cameras.size() == 1);
  CHECK(spec.cameras[0].f_number == 4);
  // No catalogue camera: the physics noise model's default sensor (calc::WellFillBudget), 10 000 e
  // full well and 10 e read noise (the renderer's own 5 e until 2026-12-22): one sensor for both.
  CHECK(spec.cameras[0].full_well_e == 10000);
  CHECK(spec.cameras[0].read_noise_e == 10);
  const lts::sim::Observation* centre = nullptr;
  for (const auto& o : run.result.observations)
    if (o.uv.x() == 640) centre = &o;
  REQUIRE(centre);
  const auto prof = lts::sim::column_profile(*centre, P.cameras, P.laser, P.trajectory, *P.simulator, spec);
  // Width: the sheet's sigma 0.1 / 4 = 0.025 mm along Y on the flat top (no widening: the normal
  // is in the laser plane), seen 300 mm away across a ray at 30 deg to the laser plane:
  // fx 0.025 cos 30 / 300 with fx = b / 0.006875 = 8727.27 px, b = 50 x 300 / (300 - 50) = 60 mm
  // (the lens focused at the standoff, DESIGN.md "Optics") -> 0.62984 px; diffraction at the
  // working F-number N (1 + m) = 4 x 1.2 = 4.8 (m = 50 / 250 at the focus):
  // 0.42 x 0.66 um x 4.8 / 6.875 um = 0.193536 px (0.16128 px at N itself); in quadrature 0.65890 px.
  const double sg = 8727.273 * 0.025 * std::cos(std::numbers::pi / 6) / 300, sb = 0.42 * 0.66 * 4.8 / 6.875;
  CHECK(prof.sigma_px == doctest::Approx(std::hypot(sg, sb)).epsilon(2e-3).scale(0));
  CHECK(prof.sigma_px == doctest::Approx(0.65890).epsilon(2e-3).scale(0));
  // Light budget: line length 2 x 390 tan 15 deg = 209.00 mm; E_b = 0.01 W / (209.00 x sqrt(2 pi)
  // x 0.025) = 7.6354e-4 W/mm2; image E_i = 0.5 E_b / (4 x 4^2 x (1 + m)^2) with m = b / z = 60 /
  // 300 = 50 / (300 - 50) = 0.2: 4.1425e-6 W/mm2; on one pixel (6.875 um)^2 for 100 us: 1.9580e-14 J = 65 053
  // photons of h c / 660 nm = 3.0098e-19 J, x QE 0.5 = 32 526 e; lowered by the blur by
  // 0.62984 / 0.65890: 31 091 e.
  CHECK(prof.peak_e == doctest::Approx(31091).epsilon(3e-3).scale(0));
  CHECK(prof.v_px == centre->uv.y());
  // The override.
  lts::sim::StripeSpec fixed = spec;
  fixed.peak_electrons = 1234;
  CHECK(lts::sim::column_profile(*centre, P.cameras, P.laser, P.trajectory, *P.simulator, fixed).peak_e == 1234);
}

TEST_CASE("[stripe] overrides the catalogue and the defaults, bad values name the line") {
  const auto scene = lts::test::scene_from(lts::test::plate_scene(
      300, 30, "",
      "[stripe]\nline_width_mm = 0.5\nexposure_us = 20\nf_number = 8\nread_noise_e = 0\nbit_depth = 12\n"));
  const lts::sim::StripeSpec s = lts::sim::stripe_spec(scene, lts::catalog::Catalog::builtin());
  CHECK(s.laser.line_width_mm == 0.5);
  CHECK(s.exposure_us == 20);
  CHECK(s.cameras[0].f_number == 8);
  CHECK(s.cameras[0].read_noise_e == 0);
  CHECK(s.cameras[0].bit_depth == 12);
  CHECK(s.cameras[0].full_well_e == 10000);  // not set: the default
  CHECK(s.reflectance == 0.5);
  // Written back (scene_writer.cpp) and read again: the same keys.
  const auto again = lts::sim::parse_scene(lts::sim::scene_to_toml(scene), scene.file, lts::catalog::Catalog::builtin());
  CHECK(again.stripe.line_width_mm == 0.5);
  CHECK(again.stripe.exposure_us == 20);
  CHECK(again.stripe.f_number == 8);
  CHECK(again.stripe.read_noise_e == 0);
  CHECK(again.stripe.bit_depth == 12);
  CHECK(again.stripe.full_well_e == 0);
  CHECK(again.stripe.peak_electrons == 0);
  CHECK_THROWS_WITH_AS(lts::test::scene_from(lts::test::plate_scene(300, 30, "", "[stripe]\nreflectance = 1.5\n")),
                       doctest::Contains("inline.toml:24: [stripe] 'reflectance' must be in [0, 1]"),
                       lts::sim::InputError);
  CHECK_THROWS_WITH_AS(lts::test::scene_from(lts::test::plate_scene(300, 30, "", "[stripe]\nwidth = 1\n")),
                       doctest::Contains("[stripe] unknown key 'width'"), lts::sim::InputError);
}

TEST_CASE("the rendered stripe and the physics noise model: one wavelength, line width and F-number for both") {
  const auto& cat = lts::catalog::Catalog::builtin();
  // The plate scene names no catalogue laser or lens: each value comes from one section.
  const std::string values = "wavelength_nm = 450\nline_width_mm = 0.3\nf_number = 11\n";
  // [stripe] alone: the physics model takes its values (and the scene is written back as given).
  const auto a = lts::test::scene_from(lts::test::plate_scene(150, 30, "", "[stripe]\n" + values + "[noise]\nmodel = \"physics\"\n"));
  CHECK(a.noise.physics.wavelength_used_nm == 450);
  CHECK(a.noise.physics.line_width_used_mm == 0.3);
  REQUIRE(a.noise.physics.cameras.size() == 1);
  CHECK(a.noise.physics.cameras[0].f_number == 11);
  CHECK(!a.noise.physics.f_number);
  const std::string written = lts::sim::scene_to_toml(a);
  const std::string noise_written = written.substr(written.find("[noise]"));
  CHECK(noise_written.find("model = \"physics\"") != std::string::npos);
  for (const char* key : {"wavelength_nm", "line_width_mm", "f_number"})
    CHECK(noise_written.substr(0, noise_written.find("\n\n")).find(key) == std::string::npos);
  // [noise] alone: the renderer takes its values.
  const auto b = lts::test::scene_from(lts::test::plate_scene(150, 30, "", "[noise]\nmodel = \"physics\"\n" + values));
  const lts::sim::StripeSpec sb = lts::sim::stripe_spec(b, cat);
  CHECK(sb.laser.wavelength_nm == 450);
  CHECK(sb.laser.line_width_mm == 0.3);
  REQUIRE(sb.cameras.size() == 1);
  CHECK(sb.cameras[0].f_number == 11);
  // Both, equal: accepted; differing: refused, naming both.
  const auto c = lts::test::scene_from(
      lts::test::plate_scene(150, 30, "", "[stripe]\n" + values + "[noise]\nmodel = \"physics\"\n" + values));
  CHECK(c.noise.physics.cameras[0].f_number == 11);
  for (const auto& [key, other_value] : {std::pair{"wavelength_nm", "500"}, {"line_width_mm", "0.5"}, {"f_number", "5"}}) {
    CAPTURE(key);
    const std::string other = std::string("[noise]\nmodel = \"physics\"\n") + values + "[stripe]\n" + key + " = " + other_value + "\n";
    try {
      (void)lts::test::scene_from(lts::test::plate_scene(150, 30, "", other));
      FAIL("accepted");
    } catch (const lts::sim::InputError& e) {
      const std::string msg = e.what();
      CHECK_MESSAGE(msg.find(std::string("'") + key + "'") != std::string::npos, msg);
      CHECK_MESSAGE(msg.find(std::string("[stripe] ") + key + " = " + other_value + " differ") != std::string::npos, msg);
    }
  }
}
