// Tests of the stripe image's speckle ([stripe] speckle = true) and of the radiometric frame
// images (render_frame, write_frame_png of a FrameImage): on the plate, the brightest pixel
// against the light budget, the saturated case, the 16-bit PNG holding the digital numbers, and
// the speckle's effect on the detected line.
#include <png.h>

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "lts/sim/output.hpp"
#include "lts/sim/stripe_image.hpp"
#include "scan_fixture.hpp"

namespace {

double phi(double x) { return 0.5 * std::erfc(-x / std::numbers::sqrt2); }

// The frame holding the plate's centre column (u = 640).
int centre_frame(const lts::sim::ScanResult& r) {
  for (const auto& o : r.observations)
    if (o.uv.x() == 640) return o.frame;
  return -1;
}

// A grey PNG decoded with libpng's reading API (the test's own reader): width, height, depth, values.
struct Decoded {
  png_uint_32 w = 0, h = 0;
  int depth = 0, colour = -1, sbit = 0;
  std::vector<unsigned> v;
};
Decoded decode_png(const std::string& bytes) {
  Decoded d;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  struct Src {
    const std::string* s;
    std::size_t at;
  } src{&bytes, 0};
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    d.depth = -1;
    return d;
  }
  png_set_read_fn(png, &src, [](png_structp p, png_bytep out, png_size_t n) {
    auto* s = static_cast<Src*>(png_get_io_ptr(p));
    std::memcpy(out, s->s->data() + s->at, n);
    s->at += n;
  });
  png_read_info(png, info);
  d.w = png_get_image_width(png, info);
  d.h = png_get_image_height(png, info);
  d.depth = png_get_bit_depth(png, info);
  d.colour = png_get_color_type(png, info);
  png_color_8p sig = nullptr;
  if (png_get_sBIT(png, info, &sig) && sig) d.sbit = sig->gray;
  std::vector<png_byte> row(png_get_rowbytes(png, info));
  for (png_uint_32 r = 0; r < d.h; ++r) {
    png_read_row(png, row.data(), nullptr);
    for (png_uint_32 c = 0; c < d.w; ++c)
      d.v.push_back(d.depth == 16 ? (unsigned{row[2 * c]} << 8) | row[2 * c + 1] : row[c]);
  }
  png_destroy_read_struct(&png, &info, nullptr);
  return d;
}

// Per frame f0 - half .. f0 + half of the run, camera 0's column centroid errors by column: the centre of
// gravity of the rendered frame (render_frame, the pixels detect_lines reads) over the rows
// round(v) +- 6, less the ideal v.
std::vector<std::map<int, double>> column_centroid_errors(const lts::test::Run& run, const lts::sim::StripeSpec& sp,
                                                          int f0, int half = 2) {
  const auto& P = run.prepared;
  std::vector<std::map<int, double>> e;
  for (int f = f0 - half; f <= f0 + half; ++f) {
    const auto img = lts::sim::render_frame(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, sp, 1, f, 0);
    std::map<int, double> m;
    for (const auto& o : run.result.observations) {
      if (o.frame != f || o.camera != 0) continue;
      const int c = static_cast<int>(o.uv.x()), r0 = static_cast<int>(std::lround(o.uv.y()));
      double s = 0, sr = 0;
      for (int r = std::max(0, r0 - 6); r <= std::min(img.height - 1, r0 + 6); ++r) {
        const double dn = img.dn[static_cast<std::size_t>(r) * static_cast<std::size_t>(img.width) + static_cast<std::size_t>(c)];
        s += dn, sr += dn * r;
      }
      if (s > 0) m[c] = sr / s - o.uv.y();
    }
    e.push_back(std::move(m));
  }
  return e;
}

// The correlation of the errors of columns k apart, pooled over the frames.
double column_correlation(const std::vector<std::map<int, double>>& e, int k) {
  std::vector<std::pair<double, double>> pairs;
  for (const auto& m : e)
    for (const auto& [c, a] : m)
      if (auto it = m.find(c + k); it != m.end()) pairs.emplace_back(a, it->second);
  double ma = 0, mb = 0;
  for (auto [a, b] : pairs) ma += a, mb += b;
  ma /= double(pairs.size()), mb /= double(pairs.size());
  double sab = 0, saa = 0, sbb = 0;
  for (auto [a, b] : pairs) sab += (a - ma) * (b - mb), saa += (a - ma) * (a - ma), sbb += (b - mb) * (b - mb);
  return sab / std::sqrt(saa * sbb);
}

// The standard deviation of the errors, pooled over the frames.
double column_error_sd(const std::vector<std::map<int, double>>& e) {
  double n = 0, s = 0, s2 = 0;
  for (const auto& m : e)
    for (const auto& [c, a] : m) n += 1, s += a, s2 += a * a;
  return std::sqrt(s2 / n - (s / n) * (s / n));
}

// The spec with shot and read noise made negligible (1e6 e at the peak, no read noise, 16 bits):
// what is left of a column centroid's error is the speckle's and the pixels'.
lts::sim::StripeSpec without_sensor_noise(lts::sim::StripeSpec spec) {
  spec.peak_electrons = 1e6;
  spec.cameras[0].full_well_e = 1e9;
  spec.cameras[0].read_noise_e = 0;
  spec.cameras[0].bit_depth = 16;
  return spec;
}

}  // namespace

TEST_CASE("radiometric frame of the plate: the brightest pixel from the light budget, 16-bit PNG of the numbers") {
  // The plate scene of test_stripe_image.cpp ("a column's profile on the plate"): its hand light
  // budget gives 31 091 e peak at 100 us; at 20 us 6218 e, sigma 0.65890 px. A 12-bit sensor of the
  // default 10 000 e well: gain (2^12 - 1) / 10 000 DN per e, read noise 5 e.
  const auto scene = lts::test::scene_from(
      lts::test::plate_scene(300, 30, "", "[stripe]\nexposure_us = 20\nbit_depth = 12\n"));
  auto run = lts::test::run_scene(scene);
  const auto& P = run.prepared;
  const lts::sim::StripeSpec spec = lts::sim::stripe_spec(scene, lts::catalog::Catalog::builtin());
  const int frame = centre_frame(run.result);
  REQUIRE(frame >= 0);
  const auto img = lts::sim::render_frame(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, spec,
                                          scene.noise.seed, frame, 0);
  REQUIRE(img.width == 1280);
  REQUIRE(img.height == 1024);
  CHECK(img.bit_depth == 12);
  const double gain = 4095.0 / 10000;
  // Each column's brightest pixel's mean (electrons): the profile's pixel integral at the row
  // nearest its centre, written here from the profile; the frame's largest of them.
  double e_max = 0, peak_e = 0;
  for (const auto& o : run.result.observations) {
    if (o.frame != frame || o.camera != 0) continue;
    const auto p = lts::sim::column_profile(o, P.cameras, P.laser, P.trajectory, *P.simulator, spec);
    const double row = std::round(p.v_px);
    const double e = p.peak_e * std::sqrt(2 * std::numbers::pi) * p.sigma_px *
                     (phi((row + 0.5 - p.v_px) / p.sigma_px) - phi((row - 0.5 - p.v_px) / p.sigma_px));
    e_max = std::max(e_max, e);
    peak_e = std::max(peak_e, p.peak_e);
  }
  // The light budget by hand: 31 091 e x 20 / 100, and a centred pixel's share of a sigma 0.65890
  // Gaussian, sqrt(2 pi) 0.65890 (2 Phi(0.5 / 0.65890) - 1) = 0.9118: at most 5670 e.
  CHECK(peak_e == doctest::Approx(6218).epsilon(3e-3).scale(0));
  CHECK(e_max <= 6218 * std::sqrt(2 * std::numbers::pi) * 0.65890 * (2 * phi(0.5 / 0.65890) - 1) * 1.003);
  CHECK(e_max > 4000);
  const unsigned brightest = *std::max_element(img.dn.begin(), img.dn.end());
  // Shot noise sqrt(e) and 5 e of read noise; the brightest of the ~2000 pixels near the peaks
  // of ~1000 columns lies about sqrt(2 ln 2000) = 3.9 of their standard deviations above the
  // mean: 5 below, 6 above, plus a DN of rounding.
  const double sd = std::sqrt(e_max + 25);
  CAPTURE(e_max);
  CAPTURE(brightest);
  CHECK(brightest >= gain * (e_max - 5 * sd) - 1);
  CHECK(brightest <= gain * (e_max + 6 * sd) + 1);
  // The PNG holds the numbers unscaled in 16 bits, sBIT 12.
  std::ostringstream os;
  lts::sim::write_frame_png(os, img);
  const Decoded d = decode_png(os.str());
  CHECK(d.depth == 16);
  CHECK(d.colour == PNG_COLOR_TYPE_GRAY);
  CHECK(d.sbit == 12);
  REQUIRE(d.w == 1280);
  REQUIRE(d.h == 1024);
  REQUIRE(d.v.size() == img.dn.size());
  CHECK(std::equal(d.v.begin(), d.v.end(), img.dn.begin()));
  CHECK(*std::max_element(d.v.begin(), d.v.end()) == brightest);
  // The same columns as lts-sim --peaks renders: a column of the frame read from the image equals
  // render_column's with the same key and observation index.
  bool compared = false;
  for (std::size_t i = 0; i < run.result.observations.size() && !compared; ++i) {
    const auto& o = run.result.observations[i];
    if (o.frame != frame || o.uv.x() != 640) continue;
    const auto p = lts::sim::column_profile(o, P.cameras, P.laser, P.trajectory, *P.simulator, spec);
    const auto w = lts::sim::row_window(p, P.cameras[0]);
    std::vector<double> col(static_cast<std::size_t>(w.count));
    lts::sim::render_column(p, spec.cameras[0], w, lts::sim::stripe_noise_key(scene.noise.seed), i, col);
    for (int j = 0; j < w.count; ++j)
      CHECK(img.dn[static_cast<std::size_t>(w.first + j) * 1280 + 640] == col[static_cast<std::size_t>(j)]);
    compared = true;
  }
  CHECK(compared);
}

TEST_CASE("radiometric frame of the plate: saturation clips at the full well, an 8-bit sensor writes 8 bits") {
  // 100 us: 31 091 e peak, three times the 10 000 e well: the line's centre reads 2^bits - 1.
  for (int bits : {8, 12}) {
    const auto scene = lts::test::scene_from(
        lts::test::plate_scene(300, 30, "", "[stripe]\nbit_depth = " + std::to_string(bits) + "\n"));
    auto run = lts::test::run_scene(scene);
    const auto& P = run.prepared;
    const auto spec = lts::sim::stripe_spec(scene, lts::catalog::Catalog::builtin());
    const auto img = lts::sim::render_frame(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, spec,
                                            scene.noise.seed, centre_frame(run.result), 0);
    const unsigned full = (1u << bits) - 1;
    CAPTURE(bits);
    CHECK(*std::max_element(img.dn.begin(), img.dn.end()) == full);
    CHECK(std::count(img.dn.begin(), img.dn.end(), full) > 500);  // the line's ~1000 columns
    std::ostringstream os;
    lts::sim::write_frame_png(os, img);
    const Decoded d = decode_png(os.str());
    CHECK(d.depth == (bits <= 8 ? 8 : 16));
    CHECK(*std::max_element(d.v.begin(), d.v.end()) == full);
  }
}

TEST_CASE("[stripe] speckle: the detected line moves by the speckle, the light is kept, off changes nothing") {
  // The plate at 20 us (about 6000 e at the peak, the centre of gravity's shot-noise error ~0.01
  // px). The speckle: sigma_geom 0.63 px, cut-off sin u' / lambda x pitch = (50 / 4) / (2 x 60) /
  // 0.66 um x 6.875 um = 1.085 cycles per px (DESIGN.md "Speckle simulation"); Dorsch's lateral
  // spread on the sensor 1 / (2 pi f_c) = 0.147 px: the speckled line's error several times the
  // plain one's.
  const std::string base = "[stripe]\nexposure_us = 20\nbit_depth = 12\n";
  const auto plain_scene = lts::test::scene_from(lts::test::plate_scene(300, 30, "", base));
  const auto speckle_scene = lts::test::scene_from(lts::test::plate_scene(300, 30, "", base + "speckle = true\n"));
  CHECK(speckle_scene.stripe.speckle);
  CHECK(!plain_scene.stripe.speckle);
  // Written back and read again.
  CHECK(lts::sim::parse_scene(lts::sim::scene_to_toml(speckle_scene), speckle_scene.file,
                              lts::catalog::Catalog::builtin()).stripe.speckle);
  CHECK_THROWS_WITH_AS(lts::test::scene_from(lts::test::plate_scene(300, 30, "", "[stripe]\nspeckle = 1\n")),
                       doctest::Contains("[stripe] 'speckle' must be true or false"), lts::sim::InputError);
  auto run = lts::test::run_scene(plain_scene);
  const auto& P = run.prepared;
  const auto plain = lts::sim::stripe_spec(plain_scene, lts::catalog::Catalog::builtin());
  const auto speckled = lts::sim::stripe_spec(speckle_scene, lts::catalog::Catalog::builtin());
  CHECK(speckled.speckle);
  // The profile's cut-off by hand.
  const lts::sim::Observation* centre = nullptr;
  for (const auto& o : run.result.observations)
    if (o.uv.x() == 640) centre = &o;
  REQUIRE(centre);
  const auto prof = lts::sim::column_profile(*centre, P.cameras, P.laser, P.trajectory, *P.simulator, plain);
  CHECK(prof.cutoff_per_px == doctest::Approx(12.5 / 120 / 0.66e-3 * 6.875e-3).epsilon(2e-3).scale(0));
  CHECK(prof.sigma_geom_px == doctest::Approx(0.62984).epsilon(2e-3).scale(0));
  const auto det = lts::calc::PeakDetector::centre_of_gravity;
  const auto v_plain = lts::sim::detect_lines(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, plain, det, 1);
  const auto v_speckle =
      lts::sim::detect_lines(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, speckled, det, 1);
  const auto e_plain = lts::sim::peak_error_stats(lts::sim::peak_errors_px(run.result, v_plain));
  const auto e_speckle = lts::sim::peak_error_stats(lts::sim::peak_errors_px(run.result, v_speckle));
  CAPTURE(e_plain.median_abs_px);
  CAPTURE(e_speckle.median_abs_px);
  CHECK(e_speckle.median_abs_px > 3 * e_plain.median_abs_px);
  CHECK(e_speckle.median_abs_px > 0.03);
  CHECK(e_speckle.median_abs_px < 0.5);
  // The light is kept: over a frame the speckled image's sum within 3 % of the plain one's (the
  // gain's mean is 1; ~1000 columns of a few independent speckles each).
  const int frame = centre_frame(run.result);
  const auto a = lts::sim::render_frame(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, plain, 1, frame, 0);
  const auto b = lts::sim::render_frame(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, speckled, 1, frame, 0);
  double sa = 0, sb = 0;
  for (auto x : a.dn) sa += x;
  for (auto x : b.dn) sb += x;
  CHECK(sb == doctest::Approx(sa).epsilon(0.03).scale(0));
  // Off: the spec without the key renders what it rendered before (the same draws).
  lts::sim::StripeSpec off = speckled;
  off.speckle = false;
  const auto v_off = lts::sim::detect_lines(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, off, det, 1);
  REQUIRE(v_off.size() == v_plain.size());
  CHECK(std::memcmp(v_off.data(), v_plain.data(), v_off.size() * sizeof(double)) == 0);  // NaN included
}
TEST_CASE("speckle gains: a column's centroid spreads as the 1D speckle model's, sampled to pixels") {
  // A column of the plate's line (sigma_geom 0.63 px, cut-off 1.085 cycles/px, centred 0.3 px off a
  // row): the centroid of profile x gain over the window, over 1000 points' screens, against the
  // centroid of lts/calc/speckle.hpp's image itself (unbinned, the test's own phases from
  // std::mt19937_64): the pixel binning and the profile's blur change it by a few %; within 12 %
  // (standard errors 2.2 % each). Both near Dorsch's lateral 1 / (2 pi f_c) = 0.147 px x 1.2 (the
  // 1D model at sigma f_c = 0.68, DESIGN.md "Speckle simulation").
  lts::sim::ColumnProfile p;
  p.v_px = 100.3;
  p.sigma_px = 0.65;
  p.sigma_geom_px = 0.63;
  p.cutoff_per_px = 1.085;
  p.peak_e = 5000;
  const lts::sim::RowWindow w{94, 13};
  lts::calc::SpeckleImager im;
  std::vector<double> scratch, gain(13);
  constexpr int n = 1000;
  double s = 0, s2 = 0;
  for (int t = 0; t < n; ++t) {
    lts::sim::speckle_gains(p, w, 5, static_cast<std::uint64_t>(t), im, scratch, gain);
    double a = 0, b = 0;
    for (int j = 0; j < 13; ++j) {
      const double row = w.first + j;
      const double e = std::exp(-0.5 * std::pow((row - p.v_px) / p.sigma_px, 2)) * gain[static_cast<std::size_t>(j)];
      a += e, b += e * (row - p.v_px);
    }
    s += b / a, s2 += (b / a) * (b / a);
  }
  const double sd_column = std::sqrt(s2 / n - (s / n) * (s / n));
  const auto g = lts::calc::speckle_grid(p.v_px, p.sigma_geom_px, p.cutoff_per_px);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<double> u(g.n), v(g.n), I(g.n);
  s = s2 = 0;
  for (int t = 0; t < n; ++t) {
    for (double& x : u) x = U(rng);
    for (double& x : v) x = U(rng);
    im.image(g, p.v_px, p.sigma_geom_px, p.cutoff_per_px, u, I, v);
    const double c = lts::calc::speckle_centroid(g, I, p.v_px, 6.5) - p.v_px;
    s += c, s2 += c * c;
  }
  const double sd_model = std::sqrt(s2 / n - (s / n) * (s / n));
  CAPTURE(sd_column);
  CAPTURE(sd_model);
  CHECK(sd_column == doctest::Approx(sd_model).epsilon(0.12).scale(0));
  CHECK(sd_model == doctest::Approx(1.2 / (2 * std::numbers::pi * 1.085)).epsilon(0.2).scale(0));
}

TEST_CASE("detect_lines' diagnostics: saturated columns by the light budget, the line's sigma on the sensor") {
  // The plate: at 100 us the line's peak is 31 091 e, so a pixel at the centre collects about
  // 28 300 e (sqrt(2 pi) 0.66 (2 Phi(0.5 / 0.66) - 1) of the peak), and even a line centred on a
  // pixel edge puts over 10 000 e in each of its two pixels: every rendered column reaches the
  // 10 000 e well. At 20 us (6218 e peak, at most 5670 e in a pixel, shot noise 75 e) none does.
  // The line's sigma on the sensor is 0.65890 px at the centre column (the frame test above).
  for (const double exposure_us : {100.0, 20.0}) {
    CAPTURE(exposure_us);
    const auto scene = lts::test::scene_from(lts::test::plate_scene(
        300, 30, "", fmt::format("[stripe]\nexposure_us = {}\nbit_depth = 12\n", exposure_us)));
    auto run = lts::test::run_scene(scene);
    const auto& P = run.prepared;
    const auto spec = lts::sim::stripe_spec(scene, lts::catalog::Catalog::builtin());
    lts::sim::LineDiagnostics d;
    const auto v = lts::sim::detect_lines(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, spec,
                                          lts::calc::PeakDetector::centre_of_gravity, scene.noise.seed, &d);
    const auto without = lts::sim::detect_lines(run.result, P.cameras, P.laser, P.trajectory, *P.simulator, spec,
                                                lts::calc::PeakDetector::centre_of_gravity, scene.noise.seed);
    CHECK(std::memcmp(v.data(), without.data(), v.size() * sizeof(double)) == 0);  // the centres unchanged
    CHECK(d.columns == run.result.observations.size());
    CHECK(d.columns > 100000);
    if (exposure_us == 100.0)
      CHECK(d.saturated == d.columns);
    else
      CHECK(d.saturated == 0);
    CHECK(d.sigma_median_px == doctest::Approx(0.65890).epsilon(0.02).scale(0));
  }
}

TEST_CASE("[stripe] speckle: the 2D screen correlates neighbouring columns as the pupil's speckle length says") {
  // The plate of the test above at N 16: the cut-off on the sensor (50 / 16) / (2 x 60) / 0.66 um
  // x 6.875 um = 0.271 cycles/px, the speckle ~1 / f_c = 3.7 px long along the line, the line's
  // sigma_geom 0.63 px centred at v = 511.5. Per column of five frames' images (render_frame, the
  // pixels detect_lines reads; shot and read noise made negligible: 1e6 e at the peak, no read
  // noise), the centre of gravity over the rows round(v) +- 6 less the ideal v; its correlation
  // between neighbouring columns u, u + 1, against the same quantity from lts/calc/speckle_2d.hpp's
  // imager driven directly (the test's own uniforms from std::mt19937_64, the line at 0.5 px off a
  // pixel centre, 4 x 4 samples per pixel): within 0.08 (standard errors ~0.02 each; measured 0.38
  // and 0.40). (The linearised line statistics of the calc test, 0.50 for pixel-wide columns here,
  // do not hold for a line this much narrower than the speckle, 0.17 / f_c: the few speckles under
  // it make the centroid's ratio non-linear; calc's imager gives 0.33 for sample columns 0.25 / f_c
  // apart where the quadrature gives 0.49, on grids of 0.25 and 0.0625 / f_c alike.) 12 px = 3.3 /
  // f_c apart: |rho| < 0.1. The 1D screen per column (the earlier model, by the scene's
  // speckle_model = "1d"): |rho| < 0.06 (seen failing with the key not passed on to the renderer:
  // rho 0.376, the 2D screen's). With the
  // scene's noise (20 us, read noise 5 e) rho falls to 0.31: dark speckles leave columns whose
  // centroid the noise moves. Seen failing (the stripe code broken, then restored): every column
  // its own strip (an independent screen each), rho -0.02; every member's gains read from the
  // strip's first column, rho 0.997.
  const std::string base = "[stripe]\nexposure_us = 20\nbit_depth = 12\nf_number = 16\nspeckle = true\n";
  const auto scene = lts::test::scene_from(lts::test::plate_scene(300, 30, "", base));
  auto run = lts::test::run_scene(scene);
  const auto& P = run.prepared;
  const auto spec = without_sensor_noise(lts::sim::stripe_spec(scene, lts::catalog::Catalog::builtin()));
  REQUIRE(spec.speckle);
  CHECK(spec.speckle_model == lts::sim::SpeckleModel::screen_2d);  // the default
  // The 1D screen by the scene's key (the scene otherwise the same, so the same scan serves).
  const auto spec_1d = without_sensor_noise(lts::sim::stripe_spec(
      lts::test::scene_from(lts::test::plate_scene(300, 30, "", base + "speckle_model = \"1d\"\n")),
      lts::catalog::Catalog::builtin()));
  REQUIRE(spec_1d.speckle_model == lts::sim::SpeckleModel::column_1d);
  const auto& obs = run.result.observations;
  const int f0 = centre_frame(run.result);
  const auto e2 = column_centroid_errors(run, spec, f0);
  const auto e1 = column_centroid_errors(run, spec_1d, f0);
  const double r2_1 = column_correlation(e2, 1), r2_12 = column_correlation(e2, 12), r1_1 = column_correlation(e1, 1);
  // The calc imager's own line, pixel-binned.
  const auto prof = lts::sim::column_profile(obs[obs.size() / 2], P.cameras, P.laser, P.trajectory, *P.simulator, spec);
  const double fc = prof.cutoff_per_px, s = prof.sigma_geom_px, d = 0.25;
  CHECK(fc == doctest::Approx(0.2713).epsilon(1e-3).scale(0));
  lts::calc::SpeckleGrid2D g = lts::calc::speckle_grid_2d(-0.5, 199.5, -5.5, 7.5, d, fc);
  g.x0 = -0.5 + 0.5 * d - std::round((-0.5 + 0.5 * d - g.x0) / d) * d;  // pixel c: x in [c - 1/2, c + 1/2)
  g.y0 = -0.5 + 0.5 * d - std::round((-0.5 + 0.5 * d - g.y0) / d) * d;
  std::vector<double> A(g.size()), u(g.size()), a(g.size()), I(g.size());
  lts::calc::speckle_line_illumination(g, 0.5, s, A);
  lts::calc::SpeckleImager2D imager;
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::vector<std::map<int, double>> ec;
  for (int t = 0; t < 150; ++t) {
    for (double& x : u) x = U(rng);
    for (double& x : a) x = U(rng);
    imager.image(g, A, fc, u, a, I);
    auto centroid = [&](int c) {
      double sum = 0, sr = 0;
      for (int r = -5; r <= 7; ++r) {
        double e = 0;
        const auto i0 = static_cast<std::size_t>(std::lround((c - 0.5 + 0.5 * d - g.x0) / d));
        const auto j0 = static_cast<std::size_t>(std::lround((r - 0.5 + 0.5 * d - g.y0) / d));
        for (std::size_t jj = j0; jj < j0 + 4; ++jj)
          for (std::size_t ii = i0; ii < i0 + 4; ++ii) e += I[jj * g.nx + ii];
        sum += e, sr += e * r;
      }
      return sr / sum - 0.5;
    };
    std::map<int, double> m;
    for (int c = 0; c + 1 < 200; c += 12) m[c] = centroid(c), m[c + 1] = centroid(c + 1);
    ec.push_back(std::move(m));
  }
  const double rc_1 = column_correlation(ec, 1);
  CAPTURE(r2_1);
  CAPTURE(rc_1);
  CAPTURE(r2_12);
  CAPTURE(r1_1);
  CHECK(std::abs(r2_1 - rc_1) < 0.08);
  CHECK(std::abs(r2_12) < 0.1);
  CHECK(std::abs(r1_1) < 0.06);
}

TEST_CASE("[stripe] speckle_model and speckle_grid: read, written back, bad values name the line") {
  // plate_scene's [stripe] header is line 23 of the inline scene: its first key is line 24.
  const std::string on = "[stripe]\nspeckle = true\n";
  const auto& devices = lts::catalog::Catalog::builtin();
  const auto plain = lts::test::scene_from(lts::test::plate_scene(300, 30, "", on));
  CHECK(plain.stripe.speckle_model == lts::sim::SpeckleModel::screen_2d);
  CHECK(!plain.stripe.speckle_exact_grid);
  const auto one = lts::test::scene_from(lts::test::plate_scene(300, 30, "", on + "speckle_model = \"1d\"\n"));
  CHECK(one.stripe.speckle_model == lts::sim::SpeckleModel::column_1d);
  CHECK(lts::sim::stripe_spec(one, devices).speckle_model == lts::sim::SpeckleModel::column_1d);
  const auto exact = lts::test::scene_from(
      lts::test::plate_scene(300, 30, "", on + "speckle_model = \"2d\"\nspeckle_grid = \"exact\"\n"));
  CHECK(exact.stripe.speckle_model == lts::sim::SpeckleModel::screen_2d);
  CHECK(exact.stripe.speckle_exact_grid);
  CHECK(lts::sim::stripe_spec(exact, devices).speckle_exact_grid);
  CHECK(!lts::sim::stripe_spec(plain, devices).speckle_exact_grid);
  CHECK(!lts::test::scene_from(lts::test::plate_scene(300, 30, "", on + "speckle_grid = \"coarse\"\n"))
             .stripe.speckle_exact_grid);
  // Written back (the scene lts-design writes) and read again; the defaults are not written.
  for (const auto* s : {&plain, &one, &exact}) {
    const std::string toml = lts::sim::scene_to_toml(*s);
    const auto back = lts::sim::parse_scene(toml, s->file, devices);
    CHECK(back.stripe.speckle_model == s->stripe.speckle_model);
    CHECK(back.stripe.speckle_exact_grid == s->stripe.speckle_exact_grid);
    if (s == &plain) CHECK(toml.find("speckle_") == std::string::npos);
  }
  auto refused = [&](const std::string& stripe, const char* message) {
    CAPTURE(stripe);
    CHECK_THROWS_WITH_AS(lts::test::scene_from(lts::test::plate_scene(300, 30, "", stripe)),
                         doctest::Contains(message), lts::sim::InputError);
  };
  refused(on + "speckle_model = \"3d\"\n",
          "inline.toml:25: [stripe] 'speckle_model' must be \"2d\" or \"1d\" (got \"3d\")");
  refused(on + "speckle_model = 2\n", "inline.toml:25: [stripe] 'speckle_model' must be a string");
  refused(on + "speckle_grid = \"fine\"\n",
          "inline.toml:25: [stripe] 'speckle_grid' must be \"coarse\" or \"exact\" (got \"fine\")");
  refused("[stripe]\nspeckle_model = \"1d\"\n", "inline.toml:24: [stripe] 'speckle_model' needs speckle = true");
  refused("[stripe]\nspeckle = false\nspeckle_grid = \"exact\"\n",
          "inline.toml:25: [stripe] 'speckle_grid' needs speckle = true");
  refused(on + "speckle_model = \"1d\"\nspeckle_grid = \"coarse\"\n",
          "inline.toml:26: [stripe] 'speckle_grid' needs speckle_model = \"2d\"");
  // The other choices read by the same check keep their words.
  refused("[noise]\nmodel = \"exact\"\n", "[noise] 'model' must be \"analytic\" or \"physics\" (got \"exact\")");
  refused("[noise]\nmodel = \"physics\"\nwavelength_nm = 660\nline_width_mm = 0.1\nf_number = 4\npeak = \"max\"\n",
          "[noise] 'peak' must be \"cog\", \"gauss\" or \"zero\" (got \"max\")");
}

TEST_CASE("[stripe] speckle_grid = \"exact\" at N 1.4: the column centroids' speckle spread below the coarse grid's") {
  // The plate at N 1.4 with a 0.02 mm line: the cut-off on the sensor (50 / 1.4) / (2 x 60) /
  // 0.66 um x 6.875 um = 3.10 cycles/px (the speckle 0.32 px, under half a pixel), the line's
  // sigma_geom about 0.13 px (0.2 x the 0.63 px of the 0.1 mm line above). The coarse grid samples no
  // finer than 1 / (2 f_c), 7 x 7 per pixel, and each pixel's sum of |U|^2 aliases the intensity's
  // finest structure; the exact one samples the intensity at its Nyquist rate 1 / (4 f_c) and the
  // line at d <= sigma_geom, 13 x 13 (DESIGN.md "Speckle simulation"). The spread of the column
  // centroids (rows round(v) +- 6) over 11 rendered frames, sensor noise made negligible (the
  // spread without speckle is below 1e-6 px): measured 0.0988 px coarse, 0.0838 px exact, 1.18;
  // about 11 000 columns each, so a standard error near 1 % on each spread. bench_speckle on
  // examples/plate.toml (0.25 px line, the threshold centre of gravity) read the coarse grid's
  // per-point sigma_z 15 % above the exact one's (docs/BENCHMARKS.md); with the 0.1 mm line here
  // (0.63 px) the two grids agree within 1 %. Seen failing with the key not passed on to the
  // renderer (stripe_spec without speckle_exact_grid): 1.000.
  const std::string base = "[stripe]\nexposure_us = 20\nbit_depth = 12\nf_number = 1.4\nline_width_mm = 0.02\n";
  const auto& devices = lts::catalog::Catalog::builtin();
  const auto off_scene = lts::test::scene_from(lts::test::plate_scene(300, 30, "", base));
  auto run = lts::test::run_scene(off_scene);
  const int f0 = centre_frame(run.result);
  auto spread = [&](const std::string& keys) {
    const auto spec = without_sensor_noise(
        lts::sim::stripe_spec(lts::test::scene_from(lts::test::plate_scene(300, 30, "", base + keys)), devices));
    return column_error_sd(column_centroid_errors(run, spec, f0, 5));
  };
  const double off = spread(""), coarse = spread("speckle = true\n"),
               exact = spread("speckle = true\nspeckle_grid = \"exact\"\n");
  CAPTURE(off);
  CAPTURE(coarse);
  CAPTURE(exact);
  CHECK(off < 1e-4);
  CHECK(coarse / exact > 1.08);
  CHECK(coarse / exact < 1.3);
  CHECK(exact == doctest::Approx(0.0838).epsilon(0.05).scale(0));
}
