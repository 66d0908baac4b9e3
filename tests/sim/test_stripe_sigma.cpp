// The physics noise model (DESIGN.md "Stripe noise from physics"): each point's sigma against the
// closed forms at the plate's working point, the exact path's draws against that sigma, the scene
// keys and their errors.
#include <doctest/doctest.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "lts/calc/stripe_noise.hpp"
#include "lts/sim/memory.hpp"
#include "lts/sim/noise.hpp"
#include "lts/sim/scene.hpp"
#include "lts/sim/simulator.hpp"
#include "point_sigma.hpp"  // sim/src: detail::stripe_sigma_quantiles
#include "lts/sim/stripe_image.hpp"
#include "scan_fixture.hpp"
#include "stripe_sigma_reference.hpp"

using namespace lts;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The median of the points' sigma_z (mm) within 1 mm of the line's centre (x = 0, the working
// point's column band) on the plate's top.
double central_median(const sim::ScanResult& r, const sim::Trajectory& traj, const std::vector<float>& v) {
  std::vector<double> c;
  for (std::size_t i = 0; i < r.observations.size(); ++i) {
    const Eigen::Vector3d p = traj.frames[r.observations[i].frame].T_rig_from_table * r.observations[i].ideal_table;
    if (std::abs(p.x()) < 1.0 && std::abs(p.z() - 10) < 1e-6) c.push_back(v[i]);
  }
  REQUIRE(c.size() > 20);
  std::nth_element(c.begin(), c.begin() + c.size() / 2, c.end());
  return c[c.size() / 2];
}

const std::string kPhysics =
    "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 8\nline_width_mm = 0.2\npeak = \"gauss\"\n";

// The plate rolled roll_deg about y under the paper's camera at 150 mm, 30 deg, with camera_extra
// in its [[camera]] and noise as its [noise].
std::string rolled_plate(double roll_deg, const std::string& camera_extra, const std::string& noise) {
  return "[part]\nmesh = \"plate.obj\"\nrotate_deg = [0, " + std::to_string(roll_deg) + ", 0]\n"
         "[[laser]]\norigin_mm = [0, 0, 400]\nfan_deg = 30\nsamples = 1024\n"
         "[[camera]]\nhres = 1280\nvres = 1024\npixel_um = 6.875\nf_mm = 50\nstandoff_mm = 150\ntilt_deg = 30\n"
         "side = \"-y\"\ntarget_mm = [0, 0, 10]\n" + camera_extra +
         "[motion]\nspeed_mm_s = 20\nframe_rate_hz = 100\nstart_mm = -5\nend_mm = 5\n" + noise;
}

// The rendered stripe of the narrow-line tests: a 0.01 mm, 660 nm line, the lens at f_number, a
// 10 000 e well with 10 e read noise, 16 bits (no quantisation of note), 5000 e at the line's peak.
sim::StripeSpec narrow_stripe(const sim::Scene& scene, double f_number) {
  sim::StripeSpec stripe = sim::stripe_spec(scene, catalog::Catalog::builtin());
  stripe.laser.line_width_mm = 0.01;
  stripe.laser.width_vs_distance.clear();
  stripe.laser.wavelength_nm = 660;
  stripe.cameras[0].f_number = f_number;
  stripe.cameras[0].full_well_e = 10000;
  stripe.cameras[0].read_noise_e = 10;
  stripe.cameras[0].bit_depth = 16;
  stripe.peak_electrons = 5000;
  return stripe;
}

}  // namespace

TEST_CASE("physics noise: speckle and the peak detector at the plate's working point, by the closed forms") {
  // The paper's camera (6.875 um, f 50) at d 150, beta 30 over a horizontal plate under a vertical
  // laser: theta = beta, sin u_obs = (50 / 8) / 300, the pixel footprint of the lens focused at d (DESIGN.md
  // "Optics") ps_v = (d - f) pixel / f = 0.01375 mm, the height per pixel g = ps_v / sin beta =
  // 0.0275 mm, the 0.2 mm line seen 0.2 cos 30 / ps_v = 12.597 px wide.
  // The lens' diffraction blur, 1.68 lambda N_w / pixel at the working F-number of the lens focused
  // at d, N_w = N (1 + m) = 8 x (1 + 50 / 100) = 12: 1.68 x 0.66 x 12 / 6.875 = 1.93536 px (1/e^2
  // full width; 1.29024 px at N itself), in quadrature: 12.745 px.
  const double speckle = calc::speckle_sigma_z_mm(660, (50.0 / 8.0) / 300.0, 30 * kDeg);  // 10.08 um
  const double ps_v = (150 - 50) * 6.875e-3 / 50, g = ps_v / std::sin(30 * kDeg);
  const double blur_px = 1.68 * 0.66 * (8 * 1.5) / 6.875;
  const double w_px = std::hypot(0.2 * std::cos(30 * kDeg) / ps_v, blur_px);
  CHECK(w_px == doctest::Approx(12.745).epsilon(1e-4).scale(0));
  SUBCASE("speckle alone (a noiseless detector: snr 1e9)") {
    const sim::Scene scene = test::scene_from(test::plate_scene(150, 30, "", kPhysics + "snr = 1e9\n"));
    test::Run run = test::run_scene(scene);
    run.prepared.simulator->stripe_sigma(run.result, run.prepared.cameras, run.prepared.laser,
                                         run.prepared.trajectory, scene.noise);
    REQUIRE(run.result.sigma_z_mm.size() == run.result.observations.size());
    // within 1 %: the band's points sit up to 1 mm off the axis and the laser rays up to 0.2 deg
    // off vertical
    CHECK(central_median(run.result, run.prepared.trajectory, run.result.sigma_z_mm) ==
          doctest::Approx(speckle).epsilon(0.01).scale(0));
    CHECK(run.result.metrics.sigma_z_mm.n == run.result.observations.size());
    CHECK(run.result.metrics.sigma_z_mm.median > 0);
    CHECK(run.result.metrics.sigma_z_mm.p95 >= run.result.metrics.sigma_z_mm.median);
  }
  SUBCASE("speckle and a Gaussian fit at snr 50") {
    const sim::Scene scene = test::scene_from(test::plate_scene(150, 30, "", kPhysics + "snr = 50\n"));
    test::Run run = test::run_scene(scene);
    run.prepared.simulator->stripe_sigma(run.result, run.prepared.cameras, run.prepared.laser,
                                         run.prepared.trajectory, scene.noise);
    const double sv_peak = calc::peak_sigma_v_px(calc::PeakDetector::gaussian_fit, w_px, 50);
    const double sv = std::sqrt(sv_peak * sv_peak + (speckle / g) * (speckle / g));
    CHECK(central_median(run.result, run.prepared.trajectory, run.result.sigma_v_px) == doctest::Approx(sv).epsilon(0.01).scale(0));
    CHECK(central_median(run.result, run.prepared.trajectory, run.result.sigma_z_mm) ==
          doctest::Approx(sv * g).epsilon(0.01).scale(0));

    // The exact path draws each point's v offset from its own sigma: (v - v_ideal) / sigma_v is
    // N(0, 1) over the > 10^4 points (the standard error of the rms is below 0.7 %).
    const auto measured = run.prepared.simulator->measure(run.result, run.prepared.cameras, run.prepared.laser,
                                                          run.prepared.trajectory, scene.noise, 3);
    double s2 = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < measured.size(); ++i) {
      if (run.result.sigma_v_px[i] <= 0) continue;
      const double z = (measured[i].uv.y() - run.result.observations[i].uv.y()) / run.result.sigma_v_px[i];
      s2 += z * z;
      ++n;
    }
    REQUIRE(n > 10000);
    CHECK(std::sqrt(s2 / double(n)) == doctest::Approx(1.0).epsilon(0.03).scale(0));
    // The analytic model of the same scene draws nothing per point and keeps no sigma.
    sim::NoiseSpec analytic;
    const auto ideal = run.prepared.simulator->measure(run.result, run.prepared.cameras, run.prepared.laser,
                                                       run.prepared.trajectory, analytic, 3);
    CHECK(ideal[0].uv.y() == run.result.observations[0].uv.y());
  }
  SUBCASE("a line narrower than the blur: 0.01 mm, centre of gravity, no speckle") {
    // geometric 0.01 cos 30 / ps_v = 0.62984 px, seen sqrt(0.62984^2 + 1.93536^2) = 2.03527 px
    // (1.43577 px with the blur at N rather than N_w); without the blur sigma_v would be that of
    // the 0.63 px line
    const std::string narrow = "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 8\n"
                               "line_width_mm = 0.01\npeak = \"cog\"\nspeckle_contrast = 0\nsnr = 70\n";
    const sim::Scene scene = test::scene_from(test::plate_scene(150, 30, "", narrow));
    test::Run run = test::run_scene(scene);
    run.prepared.simulator->stripe_sigma(run.result, run.prepared.cameras, run.prepared.laser,
                                         run.prepared.trajectory, scene.noise);
    const double geom = 0.01 * std::cos(30 * kDeg) / ps_v, seen = std::hypot(geom, blur_px);
    CHECK(seen == doctest::Approx(2.03527).epsilon(1e-5).scale(0));
    const double sv = calc::peak_sigma_v_px(calc::PeakDetector::centre_of_gravity, seen, 70);
    const double sv_geom = calc::peak_sigma_v_px(calc::PeakDetector::centre_of_gravity, geom, 70);
    CAPTURE(sv);
    CAPTURE(sv_geom);
    CHECK(sv < 0.9 * sv_geom);
    CHECK(central_median(run.result, run.prepared.trajectory, run.result.sigma_v_px) == doctest::Approx(sv).epsilon(0.01).scale(0));
  }
}

TEST_CASE("physics noise: the scene keys, the catalogue defaults and the errors") {
  // f_number from the lens (catalog::Lens::working_f_number), the SNR from the camera's light budget
  const sim::Scene a = test::scene_from(
      "[part]\nmesh = \"plate.obj\"\n[[laser]]\norigin_mm = [0, 0, 400]\n"
      "[[camera]]\ncamera = \"basler-aca1300-200um\"\nlens = \"computar-m1614-mp2\"\nstandoff_mm = 320\ntilt_deg = 30\n"
      "target_mm = [0, 0, 10]\n[motion]\nspeed_mm_s = 20\nframe_rate_hz = 100\n"
      "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nline_width_mm = 0.1\n");
  REQUIRE(a.noise.model == sim::NoiseModelKind::physics);
  REQUIRE(a.noise.physics.cameras.size() == 1);
  CHECK(a.noise.physics.cameras[0].f_number == a.cameras[0].lens->f_number_min);
  CHECK(a.noise.physics.cameras[0].f_mm == 16);
  calc::WellFillBudget b;
  if (a.cameras[0].device->full_well_e) b.full_well_e = *a.cameras[0].device->full_well_e;
  if (a.cameras[0].device->read_noise_e) b.read_noise_e = *a.cameras[0].device->read_noise_e;
  CHECK(a.noise.physics.cameras[0].snr == calc::snr_from_light_budget(b));
  // and its shot fraction, by hand S / (S + r^2), S = fill * full well (the defaults: 5000 / 5100)
  const double s_e = b.fill * b.full_well_e;
  CHECK(a.noise.physics.cameras[0].shot_fraction == doctest::Approx(s_e / (s_e + b.read_noise_e * b.read_noise_e)).epsilon(1e-12).scale(0));
  // a given snr is white noise at it (shot fraction 0)
  const sim::Scene given = test::scene_from(
      "[part]\nmesh = \"plate.obj\"\n[[laser]]\norigin_mm = [0, 0, 400]\n"
      "[[camera]]\ncamera = \"basler-aca1300-200um\"\nlens = \"computar-m1614-mp2\"\nstandoff_mm = 320\ntilt_deg = 30\n"
      "target_mm = [0, 0, 10]\n[motion]\nspeed_mm_s = 20\nframe_rate_hz = 100\n"
      "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nline_width_mm = 0.1\nsnr = 40\n");
  CHECK(given.noise.physics.cameras[0].snr == 40);
  CHECK(given.noise.physics.cameras[0].shot_fraction == 0);
  CHECK(a.noise.physics.speckle_contrast == 1.0);
  CHECK(a.noise.physics.peak == "cog");
  // written back as given
  const std::string toml = sim::scene_to_toml(a);
  CHECK(toml.find("model = \"physics\"") != std::string::npos);
  CHECK(toml.find("wavelength_nm = 660") != std::string::npos);
  CHECK(toml.find("f_number") == std::string::npos);

  auto fails = [](const std::string& noise, const char* needle) {
    CAPTURE(noise);
    try {
      test::scene_from(test::plate_scene(150, 30, "", noise));
      FAIL("accepted");
    } catch (const sim::InputError& e) {
      CHECK_MESSAGE(std::string(e.what()).find(needle) != std::string::npos, e.what());
    }
  };
  fails("[noise]\nmodel = \"physics\"\nf_number = 8\nline_width_mm = 0.2\n", "needs 'wavelength_nm'");
  fails("[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 8\n", "needs 'line_width_mm'");
  fails("[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nline_width_mm = 0.2\n", "needs 'f_number'");
  fails("[noise]\nmodel = \"phys\"\n", "'model' must be");
  fails("[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 8\nline_width_mm = 0.2\npeak = \"max\"\n",
        "'peak' must be");
  fails(kPhysics + "speckle_contrast = 2\n", "'speckle_contrast' must be in [0, 1]");
  fails("[noise]\nsnr = 20\n", "'snr' needs model = \"physics\"");
}

TEST_CASE("physics noise: one sensor with the rendered stripe, [stripe] full_well_e, read_noise_e and peak_electrons") {
  // The plate's camera (no full well or read noise in the catalogue: 10 000 e- and 10 e- by
  // default). [stripe] gives a 20 000 e- well and 3 e- read noise; written after [noise] in the
  // file, read before it. By hand (shot and read noise, EMVA 1288): S = 0.5 x 20 000 = 10 000 e-,
  // snr = S / sqrt(S + r^2) = 10 000 / sqrt(10 009) = 99.955030, shot fraction S / (S + r^2) =
  // 0.99910081; the defaults would give 70.014.
  auto scene_with = [](const std::string& stripe) {
    return test::scene_from(
        "[part]\nmesh = \"plate.obj\"\n[[laser]]\norigin_mm = [0, 0, 400]\n"
        "[[camera]]\ncamera = \"basler-aca1300-200um\"\nlens = \"computar-m1614-mp2\"\nstandoff_mm = 320\ntilt_deg = 30\n"
        "target_mm = [0, 0, 10]\n[motion]\nspeed_mm_s = 20\nframe_rate_hz = 100\n"
        "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nline_width_mm = 0.1\n" + stripe);
  };
  const sim::Scene a = scene_with("[stripe]\nfull_well_e = 20000\nread_noise_e = 3\n");
  REQUIRE(a.noise.physics.cameras.size() == 1);
  const sim::PhysicsNoiseSpec::PerCamera& pc = a.noise.physics.cameras[0];
  CHECK(pc.snr == doctest::Approx(99.955030352236).epsilon(1e-12).scale(0));
  CHECK(pc.shot_fraction == doctest::Approx(0.99910080927166).epsilon(1e-12).scale(0));
  const calc::PeakNoise lib = calc::peak_noise_from_light_budget({20000, 3, 0.5});
  CHECK(pc.snr == lib.snr);
  CHECK(pc.shot_fraction == lib.shot_fraction);
  // the rendered stripe's sensor is the same one
  const sim::StripeSpec st = sim::stripe_spec(a, catalog::Catalog::builtin());
  CHECK(st.cameras[0].full_well_e == 20000);
  CHECK(st.cameras[0].read_noise_e == 3);
  // read noise 0 (a valid value): pure shot noise, snr sqrt(S) = 100, shot fraction 1
  const sim::Scene shot = scene_with("[stripe]\nfull_well_e = 20000\nread_noise_e = 0\n");
  CHECK(shot.noise.physics.cameras[0].snr == doctest::Approx(100).epsilon(1e-14).scale(0));
  CHECK(shot.noise.physics.cameras[0].shot_fraction == 1);
  // the full well alone: the read noise next from the catalogue, else the default 10 e-
  const sim::Scene well = scene_with("[stripe]\nfull_well_e = 20000\n");
  CHECK(well.noise.physics.cameras[0].snr == doctest::Approx(10000 / std::sqrt(10100.0)).epsilon(1e-12).scale(0));
  // [stripe] peak_electrons sets the line's peak signal instead of the well fill: 3000 e-, 3 e-:
  // 3000 / sqrt(3009) = 54.690282
  const sim::Scene peak = scene_with("[stripe]\nfull_well_e = 20000\nread_noise_e = 3\npeak_electrons = 3000\n");
  CHECK(peak.noise.physics.cameras[0].snr == doctest::Approx(54.690281762293).epsilon(1e-12).scale(0));
  CHECK(peak.noise.physics.cameras[0].shot_fraction == doctest::Approx(3000.0 / 3009).epsilon(1e-12).scale(0));
  // [noise] snr still overrides all of it, as white noise
  const sim::Scene given = scene_with("snr = 40\n[stripe]\nfull_well_e = 20000\nread_noise_e = 3\n");
  CHECK(given.noise.physics.cameras[0].snr == 40);
  CHECK(given.noise.physics.cameras[0].shot_fraction == 0);
  // a peak above the full well (a saturated line) is not modelled: refused, naming the key
  try {
    scene_with("[stripe]\nfull_well_e = 20000\npeak_electrons = 30000\n");
    FAIL("accepted");
  } catch (const sim::InputError& e) {
    CHECK_MESSAGE(std::string(e.what()).find("[stripe] peak_electrons") != std::string::npos, e.what());
    CHECK_MESSAGE(std::string(e.what()).find("full well") != std::string::npos, e.what());
  }
  // and the scene written reads back with the same model
  const sim::Scene back = test::scene_from(sim::scene_to_toml(a));
  CHECK(back.noise.physics.cameras[0].snr == pc.snr);
}

namespace {

// Simulator::stripe_sigma against the plain per-point oracle (stripe_sigma_reference.hpp), every
// point's floats within kSigmaRel relative (0 where the oracle has no sigma), and the scan's own
// sigma (ScanOptions::physics_noise: computed where the tracer makes each point) equal to the
// pass's to the last bit, with the same observations as the plain scan; returns how many points
// have a sigma (> 0).
// kSigmaRel: the simulator takes its two square roots in float (PointSigma::finish), the oracle
// in double; the bound of that on the stored float is a few float ulps (2^-24 = 6e-8 each: the
// root's input rounded, the root rounded, the width's error through the curve's slope, the
// second root, the product), 1/500 of the width curve's own interpolation error (5e-4).
constexpr double kSigmaRel = 1e-6;
std::size_t check_against_reference(const sim::Scene& scene, const sim::NoiseSpec& noise, int frame_stride) {
  const sim::PreparedScene p = sim::prepare_scene(scene, 2);
  sim::ScanOptions so;
  so.frame_stride = frame_stride;
  so.coverage = false;
  so.clearance = false;
  sim::ScanResult r = p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, so);
  REQUIRE(r.observations.size() > 1000);
  p.simulator->stripe_sigma(r, p.cameras, p.laser, p.trajectory, noise);
  const test::ReferenceSigma ref = test::reference_stripe_sigma(*p.simulator, r, p.cameras, p.laser, p.trajectory, noise);
  REQUIRE(r.sigma_v_px.size() == ref.sigma_v_px.size());
  std::size_t differ = 0, positive = 0;
  double max_rel = 0;
  auto rel = [](float a, float b) { return a == b ? 0.0 : std::abs(double(a) / double(b) - 1); };  // b == 0: inf
  for (std::size_t i = 0; i < ref.sigma_v_px.size(); ++i) {
    const double e = std::max(rel(r.sigma_v_px[i], ref.sigma_v_px[i]), rel(r.sigma_z_mm[i], ref.sigma_z_mm[i]));
    max_rel = std::max(max_rel, e);
    if (!(e <= kSigmaRel)) ++differ;
    if (ref.sigma_z_mm[i] > 0) ++positive;
  }
  CHECK_MESSAGE(differ == 0, differ << " of " << ref.sigma_v_px.size() << " points differ by more than " << kSigmaRel
                                    << ", max relative " << max_rel);
  MESSAGE("the largest relative difference from the oracle: " << max_rel);
  // The quantiles (a radix select in the simulator) against std::nth_element's nearest ranks of
  // the same floats, and the oracle's within kSigmaRel.
  auto nearest_rank = [](std::vector<float> v, double q) {
    const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * double(v.size() - 1) + 0.5)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return double(v[k]);
  };
  CHECK(r.metrics.sigma_v_px.median == nearest_rank(r.sigma_v_px, 0.5));
  CHECK(r.metrics.sigma_v_px.p95 == nearest_rank(r.sigma_v_px, 0.95));
  CHECK(r.metrics.sigma_z_mm.median == nearest_rank(r.sigma_z_mm, 0.5));
  CHECK(r.metrics.sigma_z_mm.p95 == nearest_rank(r.sigma_z_mm, 0.95));
  CHECK(std::abs(r.metrics.sigma_z_mm.median / nearest_rank(ref.sigma_z_mm, 0.5) - 1) <= kSigmaRel);
  CHECK(std::abs(r.metrics.sigma_z_mm.p95 / nearest_rank(ref.sigma_z_mm, 0.95) - 1) <= kSigmaRel);
  CHECK(r.metrics.sigma_z_mm.at_q == r.metrics.sigma_z_mm.p95);
  CHECK(r.metrics.sigma_z_mm.n == ref.sigma_z_mm.size());

  sim::ScanOptions with = so;
  with.physics_noise = &noise;
  const sim::ScanResult t = p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, with);
  REQUIRE(t.observations.size() == r.observations.size());
  REQUIRE(t.sigma_v_px.size() == r.observations.size());
  REQUIRE(t.sigma_z_mm.size() == r.observations.size());
  std::size_t moved = 0, differ_scan = 0;
  for (std::size_t i = 0; i < r.observations.size(); ++i) {
    if (t.observations[i].uv != r.observations[i].uv || t.observations[i].triangle != r.observations[i].triangle)
      ++moved;
    if (t.sigma_v_px[i] != r.sigma_v_px[i] || t.sigma_z_mm[i] != r.sigma_z_mm[i]) ++differ_scan;
  }
  CHECK(moved == 0);
  CHECK_MESSAGE(differ_scan == 0, differ_scan << " of " << ref.sigma_v_px.size() << " of the scan's sigmas differ from the pass's");
  CHECK(t.metrics.sigma_v_px.median == r.metrics.sigma_v_px.median);
  CHECK(t.metrics.sigma_v_px.p95 == r.metrics.sigma_v_px.p95);
  CHECK(t.metrics.sigma_z_mm.median == r.metrics.sigma_z_mm.median);
  CHECK(t.metrics.sigma_z_mm.p95 == r.metrics.sigma_z_mm.p95);
  CHECK(t.metrics.sigma_z_mm.at_q == r.metrics.sigma_z_mm.at_q);
  CHECK(t.metrics.sigma_v_px.n == r.observations.size());
  return positive;
}

sim::NoiseSpec physics_noise(const sim::Scene& scene, const char* peak, double line_width_mm, double snr) {
  sim::NoiseSpec z;
  z.model = sim::NoiseModelKind::physics;
  z.physics.wavelength_used_nm = 660;
  z.physics.line_width_used_mm = line_width_mm;
  z.physics.peak = peak;
  for (const sim::CameraSpec& c : scene.cameras) z.physics.cameras.push_back({c.f_mm, 2.8, snr});
  return z;
}

}  // namespace

TEST_CASE("physics noise: the per-point sigma equals the plain per-point closed forms within 1e-6") {
  // The oracle evaluates every closed form at every point; the simulator takes the per-camera and
  // per-call constants out of the loop (docs/BENCHMARKS.md 2026-12-22). Scenes chosen to pass
  // every branch: a line narrower than a pixel (the clamped width) and wider ones (each detector's
  // closed form per point), a width table against the distance, lens distortion (the projection's
  // distort), oblique faces (the step block's riser) and a second camera.
  SUBCASE("the plate, the paper's camera, a 0.2 mm line (12.6 px) with the Gaussian fit") {
    const sim::Scene scene = test::scene_from(test::plate_scene(150, 30, "", kPhysics + "snr = 50\n"));
    CHECK(check_against_reference(scene, scene.noise, 1) > 10000);
  }
  SUBCASE("the plate with the fixture and lens distortion, a width table, centre of gravity") {
    const sim::Scene scene =
        sim::read_scene(std::string(LTS_SOURCE_DIR) + "/examples/plate_fixture.toml", catalog::Catalog::builtin());
    REQUIRE(!scene.cameras.empty());
    sim::NoiseSpec z = physics_noise(scene, "cog", 0.1, 70);
    z.physics.line_width_vs_distance = {{300, 0.05}, {420, 0.6}};  // 0.05 to 0.6 mm across the part
    CHECK(check_against_reference(scene, z, 4) > 1000);
  }
  SUBCASE("the step block (top faces and the riser), the zero crossing, a line under a pixel") {
    const sim::Scene scene =
        sim::read_scene(std::string(LTS_SOURCE_DIR) + "/examples/step_block_step.toml", catalog::Catalog::builtin());
    CHECK(check_against_reference(scene, physics_noise(scene, "zero", 0.05, 30), 2) > 1000);
    CHECK(check_against_reference(scene, physics_noise(scene, "gauss", 0.4, 30), 2) > 1000);
    // the floor: a wavelength of 1e-3 nm leaves a blur of 2.5e-6 px, the 0.05 mm line under a pixel
    sim::NoiseSpec z = physics_noise(scene, "zero", 0.02, 30);
    z.physics.wavelength_used_nm = 1e-3;
    CHECK(check_against_reference(scene, z, 2) > 1000);
  }
  const std::string noise = "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 4\nline_width_mm = 0.02\n";
  SUBCASE("an aperture: the blur circle per point") {
    const sim::Scene a = test::scene_from(rolled_plate(0.5, "f_number = 4\nfocus_mm = 150.4\nblur_max_px = 8\n", noise));
    CHECK(check_against_reference(a, a.noise, 1) > 10000);
  }
  SUBCASE("an aperture on a Scheimpflug sensor (the tilt's projection of the width, its blur circle)") {
    const sim::Scene b = test::scene_from(rolled_plate(2, "f_number = 4\nblur_max_px = 8\nscheimpflug_deg = 20\n", noise));
    CHECK(check_against_reference(b, b.noise, 1) > 1000);
  }
  SUBCASE("a tilted sensor (Scheimpflug): the width through the tilt's projection") {
    // The plate's camera with its sensor tilted 20 degrees: v is no longer fy Y / Z + cy, so the
    // width takes the projection (calc::Intrinsics::image_from_camera) as with distortion.
    const sim::Scene scene =
        test::scene_from(test::plate_scene(150, 30, "scheimpflug_deg = 20\n", kPhysics + "snr = 50\n"));
    REQUIRE(scene.cameras.size() == 1);
    CHECK(check_against_reference(scene, physics_noise(scene, "gauss", 0.2, 50), 2) > 1000);
  }
  SUBCASE("two cameras (the blade, both sides)") {
    const sim::Scene scene =
        sim::read_scene(std::string(LTS_SOURCE_DIR) + "/examples/blade_dual.toml", catalog::Catalog::builtin());
    REQUIRE(scene.cameras.size() == 2);
    CHECK(check_against_reference(scene, physics_noise(scene, "cog", 0.3, 70), 4) > 1000);
  }
}

TEST_CASE("physics noise: stripe_sigma's per-call checks name the bad input as the calc closed forms do") {
  // The checks the per-point calc calls made, now made once per call: a bad value set in code
  // (read_scene refuses these in a scene) throws std::invalid_argument naming it.
  const sim::Scene scene = test::scene_from(test::plate_scene(150, 30, "", kPhysics + "snr = 50\n"));
  test::Run run = test::run_scene(scene);
  auto throws = [&](sim::NoiseSpec z, const char* needle) {
    try {
      run.prepared.simulator->stripe_sigma(run.result, run.prepared.cameras, run.prepared.laser,
                                           run.prepared.trajectory, z);
      FAIL("accepted: " << std::string(needle));
    } catch (const std::invalid_argument& e) {
      CHECK_MESSAGE(std::string(e.what()).find(needle) != std::string::npos, e.what());
    }
  };
  sim::NoiseSpec z = scene.noise;
  z.physics.cameras[0].snr = 0;
  throws(z, "snr");
  z = scene.noise;
  z.physics.cameras[0].f_number = -1;
  throws(z, "f_number");
  z = scene.noise;
  z.physics.wavelength_used_nm = 0;
  throws(z, "wavelength_nm");
  z = scene.noise;
  z.physics.speckle_contrast = -0.5;
  throws(z, "speckle_contrast");
  z = scene.noise;
  z.physics.line_width_used_mm = 0;
  throws(z, "line_width_mm");
  z = scene.noise;
  z.physics.line_width_vs_distance = {{300, 0.1}, {200, 0.2}};
  throws(z, "distances must ascend");
  z = scene.noise;
  z.physics.cameras.push_back(z.physics.cameras[0]);
  throws(z, "2 cameras' parameters for 1 cameras");
  z = scene.noise;
  z.model = sim::NoiseModelKind::analytic;
  throws(z, "model is not \"physics\"");
  // A per-point check: an aperture f / N = 1000 mm wider than twice the camera's distance to
  // every point (about 300 mm), so sin u_obs >= 1 at the first point (calc::speckle_sin_u_obs).
  z = scene.noise;
  z.physics.cameras[0].f_mm = 1000;
  z.physics.cameras[0].f_number = 1;
  throws(z, "sin u_obs >= 1");
}

TEST_CASE("physics noise: the scan's own sigma throws as stripe_sigma does, and only with the physics model") {
  const sim::Scene scene = test::scene_from(test::plate_scene(150, 30, "", kPhysics + "snr = 50\n"));
  const sim::PreparedScene p = sim::prepare_scene(scene, 2);
  sim::ScanOptions so;
  so.coverage = false;
  so.clearance = false;
  auto throws = [&](const sim::NoiseSpec& z, const char* needle) {
    sim::ScanOptions o = so;
    o.physics_noise = &z;
    try {
      (void)p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, o);
      FAIL("accepted: " << std::string(needle));
    } catch (const std::invalid_argument& e) {
      CHECK_MESSAGE(std::string(e.what()).find(needle) != std::string::npos, e.what());
    }
  };
  sim::NoiseSpec z = scene.noise;
  z.physics.cameras[0].snr = 0;
  throws(z, "snr");  // before tracing
  z = scene.noise;
  z.physics.cameras[0].f_mm = 1000;
  z.physics.cameras[0].f_number = 1;
  throws(z, "sin u_obs >= 1");  // at a point, while tracing
  // Another model (or none): no sigma, and the same scan.
  const sim::ScanResult plain = p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, so);
  sim::NoiseSpec analytic;
  sim::ScanOptions o = so;
  o.physics_noise = &analytic;
  const sim::ScanResult a = p.simulator->scan(p.cameras, p.laser, p.trajectory, scene.housing, o);
  CHECK(a.sigma_v_px.empty());
  CHECK(a.sigma_z_mm.empty());
  CHECK(a.metrics.sigma_v_px.n == 0);
  REQUIRE(a.observations.size() == plain.observations.size());
  CHECK(a.observations.size() > 1000);
  // The memory estimate counts the scan's two floats per point only with the physics model:
  // 56 + 2 x 8 bytes per point, + 2 x 4.
  const sim::MemoryEstimate e0 = sim::estimate_scan_memory(*p.simulator, p.cameras, p.trajectory, so);
  const sim::MemoryEstimate ea = sim::estimate_scan_memory(*p.simulator, p.cameras, p.trajectory, o);
  sim::ScanOptions op = so;
  op.physics_noise = &scene.noise;
  const sim::MemoryEstimate ep = sim::estimate_scan_memory(*p.simulator, p.cameras, p.trajectory, op);
  CHECK(e0.bytes_per_point == 72);
  CHECK(ea.bytes_per_point == 72);
  CHECK(ep.bytes_per_point == 80);
}

TEST_CASE("physics noise: the sigma quantiles equal std::nth_element's nearest ranks on awkward arrays") {
  // detail::stripe_sigma_quantiles (a radix select on the floats' bits, with a fallback by
  // comparisons for NaN and negative values) against nth_element on a copy: ranks at floor(q (n -
  // 1) + 0.5), q = 0.5 and 0.95.
  auto nearest_rank = [](std::vector<float> v, double q) {
    const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::floor(q * double(v.size() - 1) + 0.5)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  };
  auto check = [&](const std::vector<float>& v, const std::string& what) {
    CAPTURE(what);
    sim::ScanResult r;
    r.sigma_v_px = v;
    r.sigma_z_mm = v;
    sim::detail::stripe_sigma_quantiles(r);
    CHECK(r.metrics.sigma_v_px.n == v.size());
    // compared as bits: NaN ranks compare equal to themselves that way
    auto bits = [](double x) { return std::bit_cast<std::uint32_t>(static_cast<float>(x)); };
    CHECK(bits(r.metrics.sigma_v_px.median) == bits(nearest_rank(v, 0.5)));
    CHECK(bits(r.metrics.sigma_v_px.p95) == bits(nearest_rank(v, 0.95)));
    CHECK(bits(r.metrics.sigma_z_mm.median) == bits(r.metrics.sigma_v_px.median));
  };
  std::mt19937 rng(7);
  std::vector<float> v(100001);
  // values over 40 octaves, zeros and infinities among them: the ranks' top bits differ
  std::uniform_real_distribution<double> octave(-30, 10);
  for (float& x : v) x = static_cast<float>(std::exp2(octave(rng)));
  v[5] = 0, v[77] = std::numeric_limits<float>::infinity(), v[9000] = std::numeric_limits<float>::denorm_min();
  check(v, "40 octaves");
  // one value: median and p95 in the same bin of top bits and of low bits
  check(std::vector<float>(5000, 0.0427f), "one value");
  // values within one bin of the top 16 bits (one 128th of an octave): the ranks share their top bits
  std::uniform_int_distribution<std::uint32_t> low(0, 0xffff);
  for (float& x : v) x = std::bit_cast<float>((std::bit_cast<std::uint32_t>(0.0427f) & 0xffff0000u) | low(rng));
  check(v, "one top bin");
  check({0.25f}, "a single value");
  check({3.0f, 1.0f}, "two values");
  // a NaN and a -0: the comparisons' fallback
  check({0.5f, -0.0f, 0.25f, 1.0f}, "a negative zero");
  check({0.5f, std::numeric_limits<float>::quiet_NaN(), 0.25f, 1.0f, 2.0f}, "a NaN");
}

TEST_CASE("physics noise: a narrow line's sigma_v, the lens blur included, against the rendered stripe's detection error") {
  // The plate rolled 2 deg about y, so that the line crosses the rows (about 60 px of v over the
  // columns) and the points' sub-pixel phases spread over the pixel, as the model's sigma_v assumes;
  // the paper's camera at 150 mm, 30 deg; a 0.01 mm line (0.63 px geometric), 660 nm, N 16: the
  // blur at the working F-number 16 x 1.5 = 24 (m 0.5), 1.68 x 0.66 x 24 / 6.875 = 3.87 px (2.58 px
  // at N itself). The stripe rendered (lts-sim --peaks) with the same
  // line, aperture and signal (the peak 0.5 of a 10 000 e- well, 10 e- read noise: snr 70.0, the
  // physics model's light budget) and found by the centre of gravity: the rms of the detected v
  // less the ideal, against the rms of the model's sigma_v (speckle off, C = 0). The model before
  // (the geometric width alone; here a wavelength of 1e-6 nm, which enters only the blur when C = 0)
  // is measured beside it.
  const std::string toml =
      "[part]\nmesh = \"plate.obj\"\nrotate_deg = [0, 2, 0]\n"
      "[[laser]]\norigin_mm = [0, 0, 400]\nfan_deg = 30\nsamples = 1024\n"
      "[[camera]]\nhres = 1280\nvres = 1024\npixel_um = 6.875\nf_mm = 50\nstandoff_mm = 150\ntilt_deg = 30\n"
      "side = \"-y\"\ntarget_mm = [0, 0, 10]\n"
      "[motion]\nspeed_mm_s = 20\nframe_rate_hz = 100\nstart_mm = -5\nend_mm = 5\n"
      "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 16\nline_width_mm = 0.01\npeak = \"cog\"\n"
      "speckle_contrast = 0\n";
  const sim::Scene scene = test::scene_from(toml);
  test::Run run = test::run_scene(scene);
  const auto& pr = run.prepared;
  REQUIRE(run.result.observations.size() > 20000);
  const sim::StripeSpec stripe = narrow_stripe(scene, 16);
  const std::vector<double> v =
      sim::detect_lines(run.result, pr.cameras, pr.laser, pr.trajectory, *pr.simulator, stripe, calc::PeakDetector::centre_of_gravity, 1);
  auto model_rms = [&](const sim::NoiseSpec& z) {
    sim::ScanResult r = run.result;
    pr.simulator->stripe_sigma(r, pr.cameras, pr.laser, pr.trajectory, z);
    double s2 = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < r.sigma_v_px.size(); ++i)
      if (std::isfinite(v[i]) && r.sigma_v_px[i] > 0) s2 += double(r.sigma_v_px[i]) * r.sigma_v_px[i], ++n;
    REQUIRE(n > 20000);
    return std::sqrt(s2 / double(n));
  };
  double s2 = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) continue;
    const double e = v[i] - run.result.observations[i].uv.y();
    s2 += e * e;
    ++n;
  }
  REQUIRE(n > 20000);
  const double rendered = std::sqrt(s2 / double(n));
  const double model = model_rms(scene.noise);
  sim::NoiseSpec geometric_only = scene.noise;
  geometric_only.physics.wavelength_used_nm = 1e-6;
  const double before = model_rms(geometric_only);
  MESSAGE("rendered rms " << rendered << " px, model with the blur " << model << " px, geometric width alone " << before
                          << " px");
  // measured: rendered 0.0758 px, the model 0.0755 px (0.5 % off), the geometric width alone 0.247 px
  // (with the blur at N rather than N_w in both: 0.0618 and 0.0616 px)
  CHECK(std::abs(model / rendered - 1) < 0.05);
  CHECK(std::abs(before / rendered - 1) > 0.5);
}


TEST_CASE("physics noise: the depth of field's blur circle in the line width, against the rendered stripe") {
  // The camera's aperture N 4 focused 0.4 mm beyond the plate's centre (focus_mm 150.4), the plate
  // rolled 0.5 deg: each point's blur circle c = f^2 |z - d| / (N z (d - f)) / pixel (thin lens,
  // calc::blur_circle_mm) is 0.5-5 px across the columns (blur_max_px 8 keeps them all), against a
  // geometric 0.63 px and a diffraction 1.68 x 0.66 x 5.992 / 6.875 = 0.966 px (the working
  // F-number 4 x 150.4 / 100.4 = 5.992 of the focus; 0.645 px at N). The model (c's
  // Gaussian equivalent: sigma c / 4) against the rendered stripe, which blurs alike; and the model
  // without the blur circle (the cameras' aperture removed for the sigma alone).
  const sim::Scene scene = test::scene_from(rolled_plate(
      0.5, "f_number = 4\nfocus_mm = 150.4\nblur_max_px = 8\n",
      "[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nf_number = 4\nline_width_mm = 0.01\npeak = \"cog\"\n"
      "speckle_contrast = 0\n"));
  test::Run run = test::run_scene(scene);
  const auto& pr = run.prepared;
  REQUIRE(run.result.observations.size() > 20000);
  CHECK(run.result.metrics.out_of_focus == 0);
  const sim::StripeSpec stripe = narrow_stripe(scene, 4);
  const std::vector<double> v =
      sim::detect_lines(run.result, pr.cameras, pr.laser, pr.trajectory, *pr.simulator, stripe, calc::PeakDetector::centre_of_gravity, 1);
  auto model_rms = [&](const std::vector<sim::CameraModel>& cams) {
    sim::ScanResult r = run.result;
    pr.simulator->stripe_sigma(r, cams, pr.laser, pr.trajectory, scene.noise);
    double s2 = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < r.sigma_v_px.size(); ++i)
      if (std::isfinite(v[i]) && r.sigma_v_px[i] > 0) s2 += double(r.sigma_v_px[i]) * r.sigma_v_px[i], ++n;
    REQUIRE(n > 20000);
    return std::sqrt(s2 / double(n));
  };
  double s2 = 0, c_min = 1e300, c_max = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const sim::Observation& o = run.result.observations[i];
    const double c = pr.cameras[0].blur_px(pr.cameras[0].T_cam_from_rig *
                                           (pr.trajectory.frames[o.frame].T_rig_from_table * o.ideal_table));
    c_min = std::min(c_min, c), c_max = std::max(c_max, c);
    if (!std::isfinite(v[i])) continue;
    s2 += (v[i] - o.uv.y()) * (v[i] - o.uv.y());
    ++n;
  }
  REQUIRE(n > 20000);
  CAPTURE(c_min);
  CAPTURE(c_max);
  CHECK(c_max > 2);
  const double rendered = std::sqrt(s2 / double(n));
  const double model = model_rms(pr.cameras);
  std::vector<sim::CameraModel> pinholes = pr.cameras;
  for (auto& c : pinholes) c.f_number.reset();
  const double without = model_rms(pinholes);
  MESSAGE("rendered rms " << rendered << " px, model with the blur circle " << model << " px, without it " << without
                          << " px; blur circle " << c_min << "-" << c_max << " px");
  // measured: rendered 0.0673 px, the model 0.0651 px (3.3 % off), without the blur circle 0.210 px
  CHECK(std::abs(model / rendered - 1) < 0.1);
  CHECK(std::abs(without / rendered - 1) > 0.5);
}
