// End-to-end tests of build/bin/lts-calc: outputs, JSON keys, --list, and every bad-input path
// (exit status 2, one line on stderr naming the input and what would work).
#include <doctest/doctest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <unistd.h>

#include "lts/calc/stripe_noise.hpp"

#include <nlohmann/json.hpp>

namespace {

struct Run {
  int status = -1;
  std::string out;
  std::string err;
};

Run lts_calc(const std::string& args) {
  const std::string bin = std::string(LTS_BINARY_DIR) + "/bin/lts-calc";
  const std::string err_path = std::string(LTS_BINARY_DIR) + "/test_lts_calc_stderr_" + std::to_string(::getpid()) + ".txt";
  const std::string cmd = bin + " " + args + " 2>" + err_path;
  Run r;
  FILE* p = ::popen(cmd.c_str(), "r");
  REQUIRE(p != nullptr);
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream f(err_path);
  std::stringstream ss;
  ss << f.rdbuf();
  r.err = ss.str();
  std::remove(err_path.c_str());
  return r;
}

const std::string kPaper = "--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 50 --d 150 --beta 30";

int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

bool has_nonfinite_text(const std::string& s) {
  static const std::regex re(R"((^|[^A-Za-z])(nan|inf|infinity)([^A-Za-z]|$))", std::regex::icase);
  return std::regex_search(s, re);
}

// Exit status 2, exactly one line on stderr, nothing on stdout, and every needle in the line.
void check_usage_error(const std::string& args, std::initializer_list<const char*> needles) {
  CAPTURE(args);
  const Run r = lts_calc(args);
  CAPTURE(r.err);
  CHECK(r.status == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.rfind("lts-calc: ", 0) == 0);
  CHECK(r.out.empty());
  CHECK_FALSE(has_nonfinite_text(r.err));
  for (const char* n : needles) CHECK_MESSAGE(r.err.find(n) != std::string::npos, "missing: ", n);
}

nlohmann::json json_of(const std::string& args) {
  const Run r = lts_calc(args + " --json");
  CAPTURE(args);
  CAPTURE(r.err);
  REQUIRE(r.status == 0);
  CHECK_FALSE(has_nonfinite_text(r.out));
  return nlohmann::json::parse(r.out);
}

void check_design_keys_finite(const nlohmann::json& j) {
  for (const char* key : {"model", "hres", "vres", "sensor_w_mm", "sensor_h_mm", "f_mm", "alpha_h_deg",
                          "alpha_v_deg", "d_mm", "beta_deg", "cov_x_mm", "ps_x_mm", "cov_v_mm", "ps_v_mm",
                          "cov_y_mm", "footprint_y_mm", "cov_z_mm", "ps_z_mm", "z_range_mm"}) {
    CAPTURE(key);
    CHECK(j.contains(key));
  }
  for (const auto& [key, v] : j.items())
    if (v.is_number()) {
      CAPTURE(key);
      CHECK(std::isfinite(v.get<double>()));
    }
}

// The first entry of a catalogue listing, via --list KIND --json.
std::string first_id(const std::string& kind) {
  const Run r = lts_calc("--list " + kind + " --json");
  REQUIRE(r.status == 0);
  const auto arr = nlohmann::json::parse(r.out);
  REQUIRE(arr.is_array());
  REQUIRE(!arr.empty());
  return arr.at(0).at("id").get<std::string>();
}

}  // namespace

// Hand values with the default focused thin lens (tests/calc/test_optics.cpp): b = 75, m = 0.5,
// alpha_H = 2 atan(4.4 / 75) = 6.715008 deg, COV_X = 8.8 * 100 / 50 = 17.6, PS_X = 0.01375,
// COV_V = 13.2, PS_V = 0.012890625, COV_Y = 11.431535, triangulation PS_Z = 0.02578125 and
// COV_Z = 26.4. --model paper keeps the pinhole (tests/calc/test_design.cpp): COV_X = 26.4,
// PS_X = 0.020625, PS_Z = 0.00966796875, COV_Z = 9.9.
TEST_CASE("lts-calc: the paper's example as a table") {
  const Run r = lts_calc(kPaper);
  CAPTURE(r.err);
  REQUIRE(r.status == 0);
  CHECK(r.err.empty());
  CHECK_FALSE(has_nonfinite_text(r.out));
  // Unit-labelled rows: name, value, unit.
  CHECK(std::regex_search(r.out, std::regex(R"(cov_x\s+17\.6\s+mm)")));
  CHECK(std::regex_search(r.out, std::regex(R"(ps_x\s+0\.01375\s+mm)")));
  CHECK(std::regex_search(r.out, std::regex(R"(alpha_h\s+6\.71501\s+deg)")));
  CHECK(std::regex_search(r.out, std::regex(R"(ps_z\s+0\.025781[23]\s+mm)")));
  CHECK(std::regex_search(r.out, std::regex(R"(cov_z\s+26\.4\s+mm)")));
  CHECK(std::regex_search(r.out, std::regex(R"(b\s+75\s+mm)")));
  CHECK(std::regex_search(r.out, std::regex(R"(model\s+triangulation)")));
  // Where the pinhole differs by more than 1 %, one line says so: COV_X 26.4 vs 17.6 (+50 %).
  CHECK(std::regex_search(r.out, std::regex(R"(\ndiffers\s+pinhole\s+by more than 1 %: .*cov_x_mm 26\.4)")));
  CHECK(r.out.find("d_mm 1") == std::string::npos);  // d is given: the same in both
  // --model paper prints the paper's pinhole figures and the thin lens' on its differs line.
  const Run p = lts_calc(kPaper + " --model paper");
  REQUIRE(p.status == 0);
  CHECK(std::regex_search(p.out, std::regex(R"(cov_x\s+26\.4\s+mm)")));
  CHECK(std::regex_search(p.out, std::regex(R"(\ndiffers\s+thin-lens\s+by more than 1 %: .*cov_x_mm 17\.6)")));
  // At a long standoff the two agree within 1 %: no differs line (f 16, d 3000: b / f = 1.0054).
  const Run far = lts_calc("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 16 --d 3000 --beta 30");
  REQUIRE(far.status == 0);
  CHECK(far.out.find("\ndiffers") == std::string::npos);
  // Aligned: every unit column starts at the same offset as the cov_x row's.
  const auto pos_unit = [&](const std::string& row) {
    const auto at = r.out.find("\n" + row + " ");
    REQUIRE(at != std::string::npos);
    const auto line_end = r.out.find('\n', at + 1);
    const std::string line = r.out.substr(at + 1, line_end - at - 1);
    return line.find(" mm");
  };
  CHECK(pos_unit("cov_x") == pos_unit("ps_z"));
  CHECK(pos_unit("d") == pos_unit("ps_v"));
}

TEST_CASE("lts-calc --json: keys present, finite, golden") {
  const auto t = json_of(kPaper);
  check_design_keys_finite(t);
  CHECK(t["model"] == "triangulation");
  CHECK(t["hres"] == 1280);
  CHECK(t["cov_x_mm"].get<double>() == doctest::Approx(17.6).epsilon(1e-12).scale(0));
  CHECK(t["ps_x_mm"].get<double>() == doctest::Approx(0.01375).epsilon(1e-12).scale(0));
  CHECK(t["ps_v_mm"].get<double>() == doctest::Approx(0.012890625).epsilon(1e-12).scale(0));
  CHECK(t["cov_y_mm"].get<double>() == doctest::Approx(11.431535).epsilon(1e-7).scale(0));
  CHECK(t["ps_z_mm"].get<double>() == doctest::Approx(0.02578125).epsilon(1e-12).scale(0));
  CHECK(t["alpha_h_deg"].get<double>() == doctest::Approx(6.715008).epsilon(1e-7).scale(0));
  CHECK(t["lens_model"] == "thin-lens");
  CHECK(t["b_mm"].get<double>() == doctest::Approx(75).epsilon(1e-14).scale(0));
  CHECK(t["magnification"].get<double>() == doctest::Approx(0.5).epsilon(1e-14).scale(0));
  // Depth of field at the default N 8 and c = one pixel (6.4453125 um), test_optics.cpp.
  CHECK(t["f_number"].get<double>() == 8.0);
  CHECK(t["coc_um"].get<double>() == doctest::Approx(6.4453125).epsilon(1e-14).scale(0));
  CHECK(t["dof_near_mm"].get<double>() == doctest::Approx(149.691262).epsilon(1e-8).scale(0));
  CHECK(t["dof_far_mm"].get<double>() == doctest::Approx(150.310014).epsilon(1e-8).scale(0));
  CHECK(t["scheimpflug_deg"].get<double>() == doctest::Approx(40.893395).epsilon(1e-8).scale(0));
  CHECK(t["other_lens_model"]["lens_model"] == "pinhole");
  CHECK(t["other_lens_model"]["cov_x_mm"].get<double>() == doctest::Approx(26.4).epsilon(1e-12).scale(0));
  // --f-number and --coc-um: N 16, c 6.875 um: near = 150 * 2500 / (2500 + 16 * 0.006875 * 100)
  // = 149.342891, far = 150 * 2500 / (2500 - 11) = 150.662917.
  const auto n16 = json_of(kPaper + " --f-number 16 --coc-um 6.875");
  CHECK(n16["dof_near_mm"].get<double>() == doctest::Approx(149.342891).epsilon(1e-8).scale(0));
  CHECK(n16["dof_far_mm"].get<double>() == doctest::Approx(150.662917).epsilon(1e-8).scale(0));
  // Beyond the hyperfocal distance (50 + 2500 / (8 * 0.0064453125) = 48534 mm) far is infinite: null.
  const auto hyper = json_of("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 50 --d 50000 --beta 30");
  CHECK(hyper["dof_far_mm"].is_null());
  CHECK(t["beta_deg"].get<double>() == 30.0);
  CHECK_FALSE(t.contains("roi_rows"));
  CHECK_FALSE(t.contains("speed_mm_s"));
  const auto p = json_of(kPaper + " --model paper");
  check_design_keys_finite(p);
  CHECK(p["model"] == "paper");
  CHECK(p["ps_z_mm"].get<double>() == doctest::Approx(0.00966796875).epsilon(1e-12).scale(0));
  CHECK(p["cov_z_mm"].get<double>() == doctest::Approx(9.9).epsilon(1e-12).scale(0));
  CHECK(p["cov_x_mm"].get<double>() == doctest::Approx(26.4).epsilon(1e-12).scale(0));
  CHECK(p["lens_model"] == "pinhole");
  CHECK(p["b_mm"].get<double>() == 50.0);
}

// The issue's done-when: speckle on the paper's example at 660 nm and N 8 against Dorsch et al.
// 1994's lambda / (2 pi sin u_obs sin beta), sin u_obs = (f / N) / (2 d), computed here.
TEST_CASE("lts-calc: speckle, peak detection and the binding limit on the paper's example") {
  const double pi = 3.14159265358979323846;
  const double sin_u = (50.0 / 8.0) / (2.0 * 150.0);
  const double speckle = 660e-6 / (2.0 * pi * sin_u * std::sin(30.0 * pi / 180.0));  // 0.0100841 mm
  const auto j = json_of(kPaper + " --wavelength-nm 660 --f-number 8");
  check_design_keys_finite(j);
  REQUIRE(j.contains("speckle_sigma_z_mm"));
  CHECK(std::abs(j["speckle_sigma_z_mm"].get<double>() / speckle - 1.0) < 1e-3);
  CHECK(j["sin_u_obs"].get<double>() == doctest::Approx(sin_u).epsilon(1e-12).scale(0));
  // no line width: no peak figure; ps_z 0.0258 mm > 0.0101 mm: the pixel binds (the focused thin
  // lens: PS_V = 6.4453125 um * (150 - 50) / 50 = 0.012890625 mm, ps_z = PS_V / sin 30)
  CHECK_FALSE(j.contains("peak_sigma_z_mm"));
  CHECK(j["pixel_ps_z_mm"].get<double>() == doctest::Approx(0.02578125).epsilon(1e-12).scale(0));
  CHECK(j["binding_limit"] == "pixel");
  // C scales it; --peak gauss with a 0.2 mm line at SNR 5: w = 0.2 cos 30 / ps_v = 13.437 px,
  // seen with the lens' diffraction blur at the working F-number N (1 + m) = 8 x 1.5 = 12 (the
  // lens focused at d, m = 50 / 100): 1.68 x 0.66 x 12 / 6.4453125 = 2.064384 px (1/e^2 full width;
  // 1.37610 px at N itself) in quadrature, 13.594 px; sigma_v the library's model at that width
  // and snr (calc::peak_sigma_v_px, validated in tests/calc and tests/sim: 1.598 px; the centred
  // line's first order s^2 e^(1 / 2 s^2) / (sqrt 2 SNR), s = w / 4, was 1.668 px at 13.437 px), sigma_z = sigma_v ps_v / sin 30
  const auto k = json_of(kPaper + " --wavelength-nm 660 --f-number 8 --speckle-contrast 0.5 --line-width-mm 0.2 --snr 5 --peak gauss");
  CHECK(k["speckle_sigma_z_mm"].get<double>() == doctest::Approx(speckle / 2).epsilon(1e-9).scale(0));
  const double geom_px = 0.2 * std::cos(30.0 * pi / 180.0) / 0.012890625, blur_px = 1.68 * 0.66 * 12 / 6.4453125;
  const double w_px = std::hypot(geom_px, blur_px);
  const double sv = lts::calc::peak_sigma_v_px(lts::calc::PeakDetector::gaussian_fit, w_px, 5);
  CHECK(w_px == doctest::Approx(13.594).epsilon(1e-4).scale(0));
  CHECK(sv == doctest::Approx(1.598).epsilon(1e-3).scale(0));
  CHECK(k["geometric_line_width_px"].get<double>() == doctest::Approx(geom_px).epsilon(1e-12).scale(0));
  CHECK(k["blur_working_f_number"].get<double>() == doctest::Approx(12).epsilon(1e-12).scale(0));
  CHECK(k["blur_width_px"].get<double>() == doctest::Approx(blur_px).epsilon(1e-12).scale(0));
  CHECK(k["line_width_px"].get<double>() == doctest::Approx(w_px).epsilon(1e-12).scale(0));
  CHECK(k["peak_sigma_v_px"].get<double>() == doctest::Approx(sv).epsilon(1e-12).scale(0));
  CHECK(k["peak_sigma_z_mm"].get<double>() == doctest::Approx(sv * 0.012890625 / 0.5).epsilon(1e-12).scale(0));
  CHECK(k["binding_limit"] == (sv * 0.012890625 / 0.5 > 0.02578125 ? "peak" : "pixel"));
  // at SNR 2 the peak binds (0.0758 mm > ps_z 0.0387 mm)
  CHECK(json_of(kPaper + " --line-width-mm 0.2 --snr 2 --peak gauss")["binding_limit"] == "peak");
  // speckle binds at a small aperture (N 32: 0.0403 mm)
  CHECK(json_of(kPaper + " --wavelength-nm 660 --f-number 32")["binding_limit"] == "speckle");
  // without any stripe input, no stripe keys (unchanged output)
  CHECK_FALSE(json_of(kPaper).contains("binding_limit"));
  // table rows
  const Run r = lts_calc(kPaper + " --wavelength-nm 660 --f-number 8");
  REQUIRE(r.status == 0);
  CHECK(std::regex_search(r.out, std::regex(R"(speckle_sigma_z\s+0\.0100841\s+mm)")));
  CHECK(std::regex_search(r.out, std::regex(R"(binding_limit\s+pixel)")));
  check_usage_error(kPaper + " --wavelength-nm 660 --f-number 8 --speckle-contrast 2", {"--speckle-contrast", "[0, 1]"});
  check_usage_error(kPaper + " --wavelength-nm -660 --f-number 8", {"--wavelength-nm"});
  check_usage_error(kPaper + " --line-width-mm 0.2 --snr 0", {"--snr"});
  check_usage_error(kPaper + " --laser nope", {"--laser"});
}

TEST_CASE("lts-calc: other knowns") {
  // --fov-x gives d by eq. (13) with the thin lens, d = f (1 + fov / s) = 50 * 4 = 200; --pz gives
  // beta (asin(PS_V / pz) = 30 deg for pz = 0.038671875, PS_V = pitch * 150 / 50 = 0.012890625).
  const auto j = json_of("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 50 --fov-x 26.4 --pz 0.038671875");
  check_design_keys_finite(j);
  CHECK(j["d_mm"].get<double>() == doctest::Approx(200).epsilon(1e-12).scale(0));
  CHECK(j["beta_deg"].get<double>() == doctest::Approx(30).epsilon(1e-10).scale(0));
  // Paper model, eq. (21): pz = 0.00966796875 gives 30 deg.
  const auto p = json_of("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 50 --d 150 --pz 0.00966796875 --model paper");
  CHECK(p["beta_deg"].get<double>() == doctest::Approx(30).epsilon(1e-10).scale(0));
  // --format 2/3 is 8.8 x 6.6 mm; --pixel-um 6.875 at 1280 x 960 too.
  CHECK(json_of("--format 2/3 --hres 1280 --vres 1024 --f 50 --d 150 --beta 30")["cov_x_mm"].get<double>() ==
        doctest::Approx(17.6).epsilon(1e-12).scale(0));
  CHECK(json_of("--format 2/3 --aspect 16:9 --hres 1920 --vres 1080 --f 50 --d 150 --beta 30")["sensor_h_mm"]
            .get<double>() == doctest::Approx(5.3932).epsilon(1e-4).scale(0));
  CHECK(json_of("--pixel-um 6.875 --hres 1280 --vres 960 --f 50 --d 150 --beta 30")["sensor_h_mm"].get<double>() ==
        doctest::Approx(6.6).epsilon(1e-12).scale(0));
  // Domain edges through the program: finite answers.
  check_design_keys_finite(json_of(kPaper.substr(0, kPaper.find("--beta")) + "--beta 90"));
  check_design_keys_finite(json_of("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 1e-6 --d 150 --beta 30"));
  check_design_keys_finite(json_of("--pixel-um 5 --hres 1 --vres 1 --f 50 --d 150 --beta 30 --z-range 0.001"));
  CHECK(json_of("--pixel-um 5 --hres 1 --vres 1 --f 50 --d 150 --beta 30 --z-range 0.001")["roi_rows"] == 1);
}

TEST_CASE("lts-calc: catalogue camera, ROI, frame rate and speed") {
  const std::string cam = first_id("cameras");
  const auto full = json_of("--camera " + cam + " --f 16 --d 300 --beta 30");
  check_design_keys_finite(full);
  REQUIRE(full.contains("max_fps"));
  const double ps_z = full["ps_z_mm"].get<double>();
  const int vres = full["vres"].get<int>();
  // A z range of 100.5 rows needs ceil = 101 rows and reads faster than the full frame.
  const double z = 100.5 * ps_z;
  const auto roi = json_of("--camera " + cam + " --f 16 --d 300 --beta 30 --py 0.05 --z-range " +
                           std::to_string(z));
  check_design_keys_finite(roi);
  REQUIRE(roi.contains("roi_rows"));
  CHECK(roi["roi_rows"] == 101);
  CHECK(roi["z_range_mm"].get<double>() == doctest::Approx(101 * ps_z).epsilon(1e-6).scale(0));
  REQUIRE(roi.contains("max_fps"));
  CHECK(roi["max_fps"].get<double>() >= full["max_fps"].get<double>());
  REQUIRE(roi.contains("speed_mm_s"));
  CHECK(roi["speed_mm_s"].get<double>() == doctest::Approx(0.05 * roi["max_fps"].get<double>()).epsilon(1e-12).scale(0));
  CHECK(vres > 101);
  // A chosen --fps sets the speed.
  const auto f = json_of("--camera " + cam + " --f 16 --d 300 --beta 30 --py 0.1 --fps 10");
  CHECK(f["speed_mm_s"].get<double>() == doctest::Approx(1.0).epsilon(1e-12).scale(0));
  // A lens from the catalogue gives f.
  const std::string lens = first_id("lenses");
  const auto l = json_of("--camera " + cam + " --lens " + lens + " --d 300 --beta 30");
  check_design_keys_finite(l);
  CHECK(l.contains("lens_compatible"));
}

TEST_CASE("lts-calc --list: aligned tables of the catalogue") {
  for (const char* kind : {"cameras", "lenses", "lasers", "axes"}) {
    CAPTURE(kind);
    const Run r = lts_calc(std::string("--list ") + kind);
    REQUIRE(r.status == 0);
    CHECK(r.err.empty());
    CHECK(r.out.rfind("id ", 0) == 0);
    const Run j = lts_calc(std::string("--list ") + kind + " --json");
    REQUIRE(j.status == 0);
    const auto arr = nlohmann::json::parse(j.out);
    CHECK(count_lines(r.out) == static_cast<int>(arr.size()) + 1);  // header + one row each
    if (!arr.empty()) {
      const std::string id = arr.at(0).at("id").get<std::string>();
      CHECK(r.out.find("\n" + id + " ") != std::string::npos);
    }
    // The second column starts at the same offset on every line.
    std::istringstream lines(r.out);
    std::string line;
    size_t col = std::string::npos;
    std::getline(lines, line);
    col = line.find("vendor");
    while (std::getline(lines, line)) {
      CHECK(line.size() > col);
      CHECK(line[col - 1] == ' ');
      CHECK(line[col] != ' ');
    }
  }
}

TEST_CASE("lts-calc: bad input exits 2 with one line naming the input") {
  const std::string sensor = "--sensor-mm 8.8 6.6 --hres 1280 --vres 1024";
  // Missing knowns.
  check_usage_error("--sensor-mm 8.8 6.6 --f 50 --d 150 --beta 30", {"--hres", "--vres"});
  check_usage_error("--hres 1280 --vres 1024 --f 50 --d 150 --beta 30", {"--pixel-um", "--sensor-mm", "--format"});
  check_usage_error(sensor + " --d 150 --beta 30", {"--f", "--lens"});
  check_usage_error(sensor + " --f 50 --beta 30", {"--d", "--fov-x"});
  check_usage_error(sensor + " --f 50 --d 150", {"--beta", "--pz"});
  // Conflicting knowns.
  check_usage_error("--pixel-um 5 " + kPaper, {"--pixel-um", "--sensor-mm", "conflict"});
  check_usage_error("--camera " + first_id("cameras") + " --hres 100 --f 50 --d 150 --beta 30", {"--camera", "--hres", "conflict"});
  check_usage_error("--lens " + first_id("lenses") + " " + kPaper, {"--lens", "--f", "conflict"});
  check_usage_error(kPaper + " --fov-x 30", {"--fov-x", "17.6"});
  check_usage_error(kPaper + " --pz 0.02", {"--pz", "0.025781"});
  // Non-positive or non-finite sizes.
  check_usage_error("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 0 --d 150 --beta 30", {"--f", "positive"});
  check_usage_error("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f -50 --d 150 --beta 30", {"--f", "positive"});
  check_usage_error("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 50 --d -1 --beta 30", {"--d", "positive"});
  check_usage_error("--sensor-mm 8.8 6.6 --hres 1280 --vres 1024 --f 50 --d inf --beta 30", {"--d", "finite"});
  check_usage_error("--sensor-mm 0 6.6 --hres 1280 --vres 1024 --f 50 --d 150 --beta 30", {"--sensor-mm", "positive"});
  check_usage_error("--pixel-um -3 --hres 1280 --vres 1024 --f 50 --d 150 --beta 30", {"--pixel-um", "positive"});
  check_usage_error("--sensor-mm 8.8 6.6 --hres 0 --vres 1024 --f 50 --d 150 --beta 30", {"--hres", "positive"});
  check_usage_error(kPaper + " --z-range -2", {"--z-range", "positive"});
  // Tilt outside (0, 90] and the other domain edges.
  check_usage_error(sensor + " --f 50 --d 150 --beta 0", {"--beta", "(0, 90]"});
  check_usage_error(sensor + " --f 50 --d 150 --beta 95", {"--beta", "(0, 90]"});
  check_usage_error(sensor + " --f 1e-12 --d 150 --beta 30", {"--f", "f_mm >="});
  check_usage_error(sensor + " --f 1 --d 1e308 --beta 30", {"--d", "cov_x_mm", "overflow"});
  // Infeasible: pz finer than the footprint pitch (d - f) / f: d <= 50 (1 + 0.01 / 0.0064453125)
  // = 127.576 or f >= 0.0064453125 * 150 / (0.01 + 0.0064453125) = 58.7886 (test_optics.cpp).
  check_usage_error(sensor + " --f 50 --d 150 --pz 0.01", {"--pz", "d_mm <= 127.576", "f_mm >= 58.7886"});
  // The thin lens: d at or inside f, a standoff nearer than the lens' MOD, an F-number outside its range.
  check_usage_error(sensor + " --f 50 --d 40 --beta 30", {"--d", "farther than f"});
  check_usage_error("--camera " + first_id("cameras") + " --lens computar-m1614-mp2 --d 200 --beta 30",
                    {"--d", "minimum object distance 300"});
  check_usage_error("--camera " + first_id("cameras") + " --lens computar-m1614-mp2 --d 400 --beta 30 --f-number 22",
                    {"--f-number", "F1.4 to F16"});
  check_usage_error(kPaper + " --coc-um 0", {"--coc-um", "positive"});
  check_usage_error(sensor + " --f 50 --d 150 --pz 0.03 --model paper", {"--pz", "d_mm >= 232.727"});
  check_usage_error(kPaper + " --z-range 50", {"--z-range", "largest z range is 26.4 mm"});
  check_usage_error(kPaper + " --py 0.1", {"--py", "frame rate"});
  // Unknown IDs with the nearest ones.
  const std::string cam = first_id("cameras");
  check_usage_error("--camera " + cam.substr(0, cam.size() - 1) + " --f 50 --d 150 --beta 30", {"--camera", "nearest", cam.c_str()});
  const std::string lens = first_id("lenses");
  check_usage_error("--camera " + cam + " --lens " + lens + "x --d 150 --beta 30", {"--lens", "nearest", lens.c_str()});
  // Formats.
  check_usage_error("--format 3/7 --hres 1280 --vres 1024 --f 50 --d 150 --beta 30", {"--format", "2/3"});
  check_usage_error("--format 2/3 --aspect 4-3 --hres 1280 --vres 1024 --f 50 --d 150 --beta 30", {"--aspect", "16:9"});
  check_usage_error(kPaper + " --aspect 4:3", {"--aspect", "format"});
  // CLI11 parse errors.
  check_usage_error(kPaper + " --model tri", {"--model"});
  check_usage_error("--list gizmos", {"--list"});
  check_usage_error(kPaper + " --bogus", {"--bogus"});
  check_usage_error("--sensor-mm 8.8 6.6 --hres abc --vres 1024 --f 50 --d 150 --beta 30", {"--hres"});
  check_usage_error("--sensor-mm 8.8 --hres 1280 --vres 1024", {"--sensor-mm"});
  // A catalogue directory that does not exist.
  check_usage_error("--catalog /nonexistent/lts-catalog --list cameras", {"--catalog"});
}

TEST_CASE("lts-calc --help exits 0") {
  const Run r = lts_calc("--help");
  CHECK(r.status == 0);
  CHECK(r.out.find("--pz") != std::string::npos);
}

TEST_CASE("lts-calc: a colour rolling camera's line pitch, skew and exposure (DESIGN.md sensor physics)") {
  // basler-daa3840-45uc: 3860 x 2178, 2 um, bayer-rggb, rolling; the 660 nm laser is seen by red:
  // ps_x = 2 * 2 um * (300 - 16) / 16 = 0.071 mm (the focused thin lens), ps_v = 0.071 mm,
  // ps_z = ps_v / sin 30 = 0.142 mm.
  const std::string base = "--camera basler-daa3840-45uc --f 16 --d 300 --beta 30";
  const auto mono_like = json_of(base + " --wavelength-nm 660");
  CHECK(mono_like["bayer_channel"] == "red");
  CHECK(mono_like["line_pitch_px"] == nlohmann::json::array({2, 2}));
  CHECK(mono_like["ps_x_mm"].get<double>() == doctest::Approx(0.071).epsilon(1e-12).scale(0));
  CHECK(mono_like["ps_z_mm"].get<double>() == doctest::Approx(0.142).epsilon(1e-12).scale(0));
  const auto green = json_of(base + " --wavelength-nm 520");
  CHECK(green["line_pitch_px"] == nlohmann::json::array({1, 2}));
  CHECK(green["ps_x_mm"].get<double>() == doctest::Approx(0.0355).epsilon(1e-12).scale(0));
  // A mono camera has no colour keys and unchanged figures.
  CHECK_FALSE(json_of("--camera jai-go-5000m-usb --f 16 --d 300 --beta 30").contains("line_pitch_px"));

  // Rolling skew = speed * row_time * rows, row_time from the camera's timing model.
  const auto timing = json_of("--camera basler-daa3840-45uc --roi-rows 100");
  const double row_time_us = timing["row_time_us"].get<double>();
  const auto roll = json_of(base + " --py 0.1 --z-range 10");
  REQUIRE(roll.contains("rolling_skew_mm"));
  CHECK(roll["rolling_skew_mm"].get<double>() ==
        doctest::Approx(roll["speed_mm_s"].get<double>() * row_time_us * 1e-6 * roll["roi_rows"].get<int>())
            .epsilon(1e-12).scale(0));
  CHECK(json_of("--camera jai-go-5000m-usb --f 16 --d 300 --beta 30 --py 0.1")["rolling_skew_mm"].get<double>() == 0.0);

  // Exposure, by hand: coherent-stingray-660-50-30 (50 mW, 30 deg, 0.15 mm at 300 mm), N 4,
  // m = 16 / 284, 2 um pixel, the defaults rho 0.5, T 0.9, QE 0.5, full well 10000, fill 0.5.
  const auto e = json_of(base + " --py 0.1 --z-range 10 --laser coherent-stingray-660-50-30 --f-number 4");
  const double pi = 3.14159265358979;
  const double length_m = 2 * 0.3 * std::tan(15 * pi / 180);
  const double E = 0.05 / length_m * std::sqrt(8 / pi) / 0.15e-3;
  const double m = 16.0 / 284.0;
  const double Ei = pi * (0.5 * E / pi) * 0.9 / (4 * 16 * (1 + m) * (1 + m));
  const double e_per_s = 0.5 * Ei * 4e-12 / (6.62607015e-34 * 299792458 / 660e-9);
  const double t_us = 5000 / e_per_s * 1e6;
  REQUIRE(e.contains("exposure_us"));
  CHECK(e["exposure_us"].get<double>() == doctest::Approx(t_us).epsilon(1e-9).scale(0));
  CHECK(e["exposure_f_number"].get<double>() == 4.0);
  // The bound: 1e6 / exposure against the readout at the ROI; the speed follows the frame rate.
  const double readout = e["max_fps"].get<double>();
  CHECK(e["fps_bound"] == (1e6 / t_us < readout ? "exposure" : "readout"));
  CHECK(e["fps_hz"].get<double>() == doctest::Approx(std::min(readout, 1e6 / t_us)).epsilon(1e-12).scale(0));
  CHECK(e["motion_blur_mm"].get<double>() ==
        doctest::Approx(e["speed_mm_s"].get<double>() * t_us * 1e-6).epsilon(1e-9).scale(0));
  // A weak exposure at N 16 (16x longer) on a fast ROI: the exposure bounds the rate.
  const auto slow = json_of(base + " --py 0.1 --z-range 1 --laser coherent-stingray-660-50-30 --f-number 16 "
                                   "--reflectance 0.05");
  CHECK(slow["fps_bound"] == "exposure");
  CHECK(slow["fps_hz"].get<double>() == doctest::Approx(1e6 / slow["exposure_us"].get<double>()).epsilon(1e-12).scale(0));
  check_usage_error(base + " --reflectance 0.3", {"--reflectance", "--laser"});
  check_usage_error(base + " --laser coherent-stingray-660-50-30 --f-number 4 --reflectance 2", {"--reflectance"});
}
