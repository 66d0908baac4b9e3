// The TOML loader: Catalog::add_toml. Every rejection is a CatalogError that starts "file:line: ".
// The keys, their types, units and ranges are listed once per kind below (and in catalog/README.md).
#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <fmt/format.h>
#include <toml++/toml.h>

#include "lts/catalog/catalog.hpp"
#include "lts/catalog/toml_reader.hpp"

namespace lts::catalog {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Datasheet tables round their rates (3 significant figures, or to the next whole Hz): a model or
// table entry may differ from another by this much before it counts as a contradiction.
constexpr double kTableRounding = 0.01;

// Reads one [[camera]] / [[lens]] / ... table on the shared checked reader (lts::TomlTable, which
// knows each value's line and which keys were consumed, so that any other key is reported as
// unknown, and checks numbers and integers against their ranges; the scene's reader is on it
// too); the catalogue's wording of its messages is here.
class Entry {
 public:
  Entry(const toml::table& table, std::string file, std::string kind, std::size_t index)
      : table_(table, std::move(file)), kind_(std::move(kind)) {
    label_ = fmt::format("{} #{}", kind_, index + 1);
  }

  int line_of(const toml::node* node) const { return table_.line_or_table(node); }
  int table_line() const { return TomlTable::line(&table_.table()); }
  std::string where(const toml::node* node) const { return fmt::format("{}:{}", file(), line_of(node)); }

  [[noreturn]] void fail(const toml::node* node, const std::string& what) const {
    throw CatalogError(fmt::format("{}: {}: {}", where(node), label_, what));
  }

  // The id first, so that later messages name the device.
  std::string read_id() {
    std::string id = string("id");
    if (id.empty()) fail(table_.peek("id"), "key 'id' must not be empty");
    for (char c : id) {
      const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '.' || c == '_';
      if (!ok) {
        fail(table_.peek("id"),
             fmt::format("key 'id' = \"{}\" must hold only lowercase letters, digits, '-', '.' and '_'", id));
      }
    }
    label_ = fmt::format("{} '{}'", kind_, id);
    return id;
  }

  const toml::node* node(std::string_view key, bool required) {
    const toml::node* n = table_.take(key);
    if (!n && required) fail(nullptr, fmt::format("missing required key '{}'", key));
    return n;
  }

  std::string string(std::string_view key) {
    const toml::node* n = node(key, true);
    if (!n->is_string()) fail(n, fmt::format("key '{}' must be a string, got {}", key, type_name(*n)));
    return std::string(*n->value<std::string_view>());
  }

  std::string choice(std::string_view key, std::initializer_list<std::string_view> allowed) {
    std::string value = string(key);
    if (std::find(allowed.begin(), allowed.end(), value) == allowed.end()) {
      std::string list;
      for (std::string_view a : allowed) list += fmt::format("{}\"{}\"", list.empty() ? "" : ", ", a);
      fail(table_.peek(key), fmt::format("key '{}' = \"{}\" must be one of {}", key, value, list));
    }
    return value;
  }

  // A number (integer or float) in (lo, hi] when lo_open, else [lo, hi].
  std::optional<double> number(std::string_view key, bool required, double lo, bool lo_open, double hi,
                               std::string_view unit) {
    const toml::node* n = node(key, required);
    if (!n) return std::nullopt;
    double v = 0;
    const TomlTable::Check check = TomlTable::number(*n, lo, lo_open, hi, v);
    if (check == TomlTable::Check::ok) return v;
    const std::string want = describe(lo, lo_open, hi, unit);
    if (check == TomlTable::Check::wrong_type) fail(n, fmt::format("key '{}' must be {}, got {}", key, want, type_name(*n)));
    fail(n, fmt::format("key '{}' must be {}, got {}", key, want, v));
  }
  double required_number(std::string_view key, double lo, bool lo_open, double hi, std::string_view unit) {
    return *number(key, true, lo, lo_open, hi, unit);
  }

  int integer(std::string_view key, std::int64_t lo, std::int64_t hi, std::string_view unit) {
    const toml::node* n = node(key, true);
    std::int64_t v = 0;
    const TomlTable::Check check = TomlTable::integer(*n, lo, hi, v);
    if (check == TomlTable::Check::ok) return static_cast<int>(v);
    const std::string want = fmt::format("an integer in [{}, {}]{}{}", lo, hi, unit.empty() ? "" : " ", unit);
    if (check == TomlTable::Check::wrong_type) fail(n, fmt::format("key '{}' must be {}, got {}", key, want, type_name(*n)));
    fail(n, fmt::format("key '{}' must be {}, got {}", key, want, v));
  }

  std::optional<std::string> optional_string(std::string_view key) {
    const toml::node* n = node(key, false);
    if (!n) return std::nullopt;
    if (!n->is_string()) fail(n, fmt::format("key '{}' must be a string, got {}", key, type_name(*n)));
    return std::string(*n->value<std::string_view>());
  }

  bool boolean(std::string_view key) {
    const toml::node* n = node(key, false);
    if (!n) return false;
    if (!n->is_boolean()) fail(n, fmt::format("key '{}' must be true or false, got {}", key, type_name(*n)));
    return *n->value<bool>();
  }

  // A TOML date (2026-12-15, no quotes), as "YYYY-MM-DD".
  std::optional<std::string> date(std::string_view key) {
    const toml::node* n = node(key, false);
    if (!n) return std::nullopt;
    if (!n->is_date()) fail(n, fmt::format("key '{}' must be a date (YYYY-MM-DD, no quotes), got {}", key, type_name(*n)));
    const toml::date d = *n->value<toml::date>();
    return fmt::format("{:04}-{:02}-{:02}", d.year, d.month, d.day);
  }

  // An array of numbers, each in [lo, hi] (lo excluded when lo_open); count 0 = any length >= 1.
  std::vector<double> numbers(std::string_view key, std::size_t count, double lo, bool lo_open, double hi,
                              std::string_view unit) {
    const toml::node* n = node(key, false);
    std::vector<double> out;
    if (!n) return out;
    const toml::array* a = n->as_array();
    const std::string want = count ? fmt::format("an array of {} numbers", count) : "an array of numbers";
    if (!a || (count && a->size() != count) || a->empty()) fail(n, fmt::format("key '{}' must be {}", key, want));
    for (const toml::node& v : *a) out.push_back(checked_number(key, v, lo, lo_open, hi, unit));
    return out;
  }

  // [[x, y], ...] with x ascending strictly; x in [x_lo, x_hi], y in (0, y_hi].
  std::vector<std::pair<double, double>> pairs(std::string_view key, double x_lo, double x_hi, double y_hi,
                                               std::string_view x_unit, std::string_view y_unit) {
    const toml::node* n = node(key, false);
    std::vector<std::pair<double, double>> out;
    if (!n) return out;
    const toml::array* a = n->as_array();
    if (!a || a->empty()) fail(n, fmt::format("key '{}' must be an array of [{}, {}] pairs", key, x_unit, y_unit));
    for (const toml::node& item : *a) {
      const toml::array* p = item.as_array();
      if (!p || p->size() != 2) fail(&item, fmt::format("key '{}': each entry must be a [{}, {}] pair", key, x_unit, y_unit));
      const double x = checked_number(key, *p->get(0), x_lo, false, x_hi, x_unit);
      const double y = checked_number(key, *p->get(1), 0, true, y_hi, y_unit);
      if (!out.empty() && x <= out.back().first) {
        fail(&item, fmt::format("key '{}': {} = {} must be above the previous entry's {}", key, x_unit, x, out.back().first));
      }
      out.emplace_back(x, y);
    }
    return out;
  }

  // source, checked, unverified (DESIGN.md "Catalogue conventions"): a checked entry's source is
  // the URL it was read from and checked the date; an unverified one has no checked date.
  void provenance(std::string& source, std::string& checked, bool& unverified) {
    source = string("source");
    unverified = boolean("unverified");
    const std::optional<std::string> day = date("checked");
    if (unverified) {
      if (day) fail(table_.peek("checked"), "key 'checked' contradicts 'unverified = true'");
      return;
    }
    if (!day) fail(nullptr, "missing key 'checked' (the date the source was read), or set 'unverified = true'");
    checked = *day;
    if (source.rfind("https://", 0) != 0 && source.rfind("http://", 0) != 0) {
      fail(table_.peek("source"), fmt::format("key 'source' = \"{}\" must be the URL the figures were read from "
                                             "(or set 'unverified = true')", source));
    }
  }

  // The keys every device ends with, then the end of the entry: its price (price_eur needs
  // price_source, the URL and date it was read from), its provenance, and any key not read is
  // unknown.
  template <class Device>
  void finish(Device& d) {
    d.price_eur = number("price_eur", false, 0, true, 1e7, "EUR");
    d.price_source = optional_string("price_source").value_or("");
    provenance(d.source, d.checked, d.unverified);
    reject_unknown_keys();
    if (d.price_eur && d.price_source.empty()) fail(raw("price_eur"), "key 'price_eur' needs 'price_source' (URL and date)");
  }

  const toml::node* raw(std::string_view key) { return node(key, false); }

  // Any key not read is unknown; report the first one in file order.
  void reject_unknown_keys() const {
    const auto unused = table_.unused();
    if (!unused.empty()) fail(unused.front().second, fmt::format("unknown key '{}'", unused.front().first));
  }

  const std::string& file() const { return table_.file(); }

  double checked_number(std::string_view key, const toml::node& v, double lo, bool lo_open, double hi,
                        std::string_view unit) const {
    double x = 0;
    const TomlTable::Check check = TomlTable::number(v, lo, lo_open, hi, x);
    if (check == TomlTable::Check::ok) return x;
    const std::string want = describe(lo, lo_open, hi, unit);
    if (check == TomlTable::Check::wrong_type) fail(&v, fmt::format("key '{}' must hold {}, got {}", key, want, type_name(v)));
    fail(&v, fmt::format("key '{}' must hold {}, got {}", key, want, x));
  }

 private:
  static std::string describe(double lo, bool lo_open, double hi, std::string_view unit) {
    std::string s;
    if (lo == 0 && lo_open) {
      s = "a positive number";
    } else if (lo == 0) {
      s = "a non-negative number";
    } else {
      s = fmt::format("a number {} {}", lo_open ? ">" : ">=", lo);
    }
    if (hi < kInf) s += fmt::format(" <= {}", hi);
    if (!unit.empty()) s += fmt::format(" ({})", unit);
    return s;
  }
  static std::string type_name(const toml::node& n) { return TomlTable::type_name(n); }

  TomlTable table_;
  std::string kind_;
  std::string label_;
};

const std::initializer_list<std::string_view> kMounts = {"C", "CS", "S", "F", "M42", "TFL", "M58"};

Camera read_camera(Entry& e) {
  Camera c;
  c.id = e.read_id();
  c.vendor = e.string("vendor");
  c.model = e.string("model");
  c.sensor = e.string("sensor");
  c.kind = e.optional_string("kind").value_or("area") == "3d" ? CameraKind::sheet_of_light : CameraKind::area;
  if (const auto k = e.optional_string("kind"); k && *k != "area" && *k != "3d") {
    e.fail(e.raw("kind"), fmt::format("key 'kind' = \"{}\" must be one of \"area\", \"3d\"", *k));
  }
  c.tech = e.choice("tech", {"cmos", "ccd"}) == "ccd" ? SensorTech::ccd : SensorTech::cmos;
  c.shutter = e.choice("shutter", {"global", "rolling"}) == "rolling" ? Shutter::rolling : Shutter::global;
  const std::string colour = e.choice("colour", {"mono", "bayer-rggb", "bayer-bggr", "bayer-grbg", "bayer-gbrg"});
  c.colour = colour == "bayer-rggb"   ? Colour::bayer_rggb
             : colour == "bayer-bggr" ? Colour::bayer_bggr
             : colour == "bayer-grbg" ? Colour::bayer_grbg
             : colour == "bayer-gbrg" ? Colour::bayer_gbrg
                                      : Colour::mono;
  c.hres = e.integer("hres", 1, 100000, "pixels");
  c.vres = e.integer("vres", 1, 100000, "pixels");
  c.pixel_um = e.required_number("pixel_um", 0, true, 100, "um");
  c.fps_full_hz = e.required_number("fps_full_hz", 0, true, 1e6, "Hz");
  const std::optional<double> overhead_us = e.number("frame_overhead_us", false, 0, false, 1e6, "us");
  c.frame_overhead_us = overhead_us.value_or(0.0);
  const std::optional<double> row_time_us = e.number("row_time_us", false, 0, true, 1e4, "us");
  c.timing_from_datasheet = overhead_us || row_time_us;
  for (const auto& [rows, fps] : e.pairs("roi_fps", 1, c.vres, 1e7, "rows", "Hz")) {
    if (rows != std::floor(rows)) e.fail(e.raw("roi_fps"), fmt::format("key 'roi_fps': rows = {} must be an integer", rows));
    c.roi_fps.emplace_back(static_cast<int>(rows), fps);
  }
  c.min_exposure_us = e.number("min_exposure_us", false, 0, true, 1e7, "us").value_or(0.0);  // 0 = not published
  c.fps_max_hz = e.number("fps_max_hz", false, 0, true, 1e7, "Hz");
  c.fps_full_link_default_hz = e.number("fps_full_link_default_hz", false, 0, true, 1e6, "Hz");
  c.trigger_fraction = e.number("trigger_fraction", false, 0, true, 1, "").value_or(1.0);
  c.bit_depth = e.integer("bit_depth", 1, 32, "bits");
  c.mount = e.choice("mount", kMounts);
  if (const toml::node* n = e.raw("peak_modes")) {
    const toml::array* a = n->as_array();
    if (!a || a->empty()) e.fail(n, "key 'peak_modes' must be an array of { name = \"...\", subpixel_px = ... } tables");
    for (const toml::node& item : *a) {
      const toml::table* t = item.as_table();
      const toml::node* name = t ? t->get("name") : nullptr;
      const toml::node* sub = t ? t->get("subpixel_px") : nullptr;
      if (!t || t->size() != 2 || !name || !name->is_string() || !sub) {
        e.fail(&item, "key 'peak_modes': each entry must be { name = \"...\", subpixel_px = ... } and nothing else");
      }
      const double step = e.checked_number("peak_modes", *sub, 0, true, 1, "px");
      c.peak_modes.push_back({std::string(*name->value<std::string_view>()), step});
    }
  }
  if (const toml::node* n = e.raw("qe_pct")) {
    const toml::table* t = n->as_table();
    if (!t) e.fail(n, "key 'qe_pct' must be a table { 405 = ..., 450 = ..., 520 = ..., 660 = ..., 808 = ... }");
    for (const auto& [k, v] : *t) {
      const std::string_view nm = k.str();
      if (nm != "405" && nm != "450" && nm != "520" && nm != "660" && nm != "808") {
        e.fail(&v, fmt::format("key 'qe_pct': wavelength {} nm must be one of 405, 450, 520, 660, 808", nm));
      }
      c.qe_pct[std::stoi(std::string(nm))] = e.checked_number("qe_pct", v, 0, false, 100, "%");
    }
  }
  c.full_well_e = e.number("full_well_e", false, 0, true, 1e7, "e-");
  c.read_noise_e = e.number("read_noise_e", false, 0, true, 1e4, "e-");
  c.interface = e.optional_string("interface").value_or("");
  if (const auto v = e.numbers("size_mm", 3, 0, true, 2000, "mm"); !v.empty()) c.size_mm = std::array<double, 3>{v[0], v[1], v[2]};
  c.mass_g = e.number("mass_g", false, 0, true, 1e5, "g");
  e.finish(c);

  const double full_frame_us = 1e6 / c.fps_full_hz;
  if (c.frame_overhead_us >= full_frame_us) {
    e.fail(nullptr, fmt::format("frame_overhead_us = {} must be below the full frame time 1e6/fps_full_hz = {:.4g} us",
                                c.frame_overhead_us, full_frame_us));
  }
  if (row_time_us) {
    c.row_time_us = *row_time_us;
    // The timing model must reproduce the datasheet's full-frame rate within 5 %; slower by more
    // than that would contradict fps_full_hz. (Faster is allowed: the interface limits the rate.)
    const double model_full_hz = 1e6 / (c.frame_overhead_us + c.vres * c.row_time_us);
    if (model_full_hz < c.fps_full_hz * 0.95) {
      e.fail(nullptr, fmt::format("ROI timing frame_overhead_us + vres * row_time_us = {:.4g} us gives {:.4g} Hz "
                                  "at full height, slower than fps_full_hz = {}",
                                  c.frame_overhead_us + c.vres * c.row_time_us, model_full_hz, c.fps_full_hz));
    }
  } else {
    // No datasheet row time: derive it from the full-frame rate.
    c.row_time_us = (full_frame_us - c.frame_overhead_us) / c.vres;
  }
  if (c.fps_max_hz && *c.fps_max_hz < c.fps_full_hz) {
    e.fail(nullptr, fmt::format("fps_max_hz = {} is below fps_full_hz = {}", *c.fps_max_hz, c.fps_full_hz));
  }
  if (c.fps_full_link_default_hz && *c.fps_full_link_default_hz > c.fps_full_hz) {
    e.fail(e.raw("fps_full_link_default_hz"), fmt::format("fps_full_link_default_hz = {} is above fps_full_hz = {}",
                                                          *c.fps_full_link_default_hz, c.fps_full_hz));
  }
  // The measured table: fewer rows never read slower, and no height slower than the full frame.
  for (std::size_t i = 0; i < c.roi_fps.size(); ++i) {
    const auto [rows, fps] = c.roi_fps[i];
    if (fps < c.fps_full_hz * (1 - kTableRounding) || (i && fps > c.roi_fps[i - 1].second)) {
      e.fail(e.raw("roi_fps"), fmt::format("key 'roi_fps': {} Hz at {} rows must not be above the rate at fewer rows "
                                           "nor below fps_full_hz = {}", fps, rows, c.fps_full_hz));
    }
  }
  // The vendor's formula must not promise more than the vendor's own table (within its rounding).
  if (c.timing_from_datasheet && c.tech == SensorTech::cmos) {
    for (const auto& [rows, fps] : c.roi_fps) {
      const double model_hz = 1e6 / (c.frame_overhead_us + rows * c.row_time_us);
      if (model_hz > fps * (1 + kTableRounding)) {
        e.fail(e.raw("roi_fps"), fmt::format("the timing model frame_overhead_us + rows * row_time_us gives {:.5g} Hz "
                                             "at {} rows, above the table's {} Hz", model_hz, rows, fps));
      }
    }
  }
  if (c.is_3d()) {
    if (c.roi_fps.empty()) e.fail(nullptr, "a 3D camera (kind = \"3d\") needs its profile rates 'roi_fps'");
    if (c.peak_modes.empty()) e.fail(nullptr, "a 3D camera (kind = \"3d\") needs its 'peak_modes'");
  } else if (!c.peak_modes.empty()) {
    e.fail(e.raw("peak_modes"), "key 'peak_modes' is for 3D cameras (kind = \"3d\")");
  }
  return c;
}

Lens read_lens(Entry& e) {
  Lens l;
  l.id = e.read_id();
  l.vendor = e.string("vendor");
  l.model = e.string("model");
  l.f_mm = e.required_number("f_mm", 0, true, 2000, "mm");
  l.mount = e.choice("mount", kMounts);
  // The datasheet's image circle wins; the format's nominal diameter only where none is given.
  const std::optional<double> circle_mm = e.number("image_circle_mm", false, 0, true, 100, "mm");
  l.format = e.optional_string("format").value_or("");
  const std::optional<double> format_mm = lens_format_circle_mm(l.format);
  if (!l.format.empty() && !format_mm) {
    e.fail(e.raw("format"), fmt::format("key 'format' = \"{}\" must be one of \"1/3\", \"1/2\", \"1/1.8\", \"2/3\", "
                                        "\"1/1.2\", \"1\", \"1.1\" (inches)", l.format));
  }
  if (!circle_mm && !format_mm) {
    e.fail(nullptr, "missing key 'image_circle_mm' (the datasheet's image circle) or 'format' (e.g. \"2/3\")");
  }
  l.image_circle_from_datasheet = circle_mm.has_value();
  l.image_circle_mm = circle_mm ? *circle_mm : *format_mm;
  l.f_number_min = e.required_number("f_number_min", 0.5, false, 64, "");
  l.f_number_max = e.required_number("f_number_max", 0.5, false, 128, "");
  l.mod_mm = e.required_number("mod_mm", 0, true, 1e5, "mm");
  l.distortion_pct = e.number("distortion_pct", false, 0, false, 100, "%");
  l.scheimpflug_adapter = e.boolean("scheimpflug_adapter");
  e.finish(l);
  if (l.f_number_max < l.f_number_min) {
    e.fail(nullptr, fmt::format("f_number_max = {} is below f_number_min = {}", l.f_number_max, l.f_number_min));
  }
  return l;
}

Laser read_laser(Entry& e) {
  Laser l;
  l.id = e.read_id();
  l.vendor = e.string("vendor");
  l.model = e.string("model");
  l.wavelength_nm = e.required_number("wavelength_nm", 200, false, 12000, "nm");
  l.fan_deg = e.required_number("fan_deg", 0, true, 170, "deg");
  l.power_mw = e.required_number("power_mw", 0, true, 1e5, "mW");
  l.line_width_mm = e.required_number("line_width_mm", 0, true, 100, "mm");
  l.working_distance_mm = e.required_number("working_distance_mm", 0, true, 1e5, "mm");
  l.line_width_vs_distance = e.pairs("line_width_vs_distance", 0, 1e5, 100, "mm", "mm");
  l.laser_class = e.optional_string("laser_class").value_or("");
  if (!l.laser_class.empty()) {
    static const std::set<std::string> classes = {"1", "1M", "2", "2M", "3R", "3B", "4"};
    if (!classes.count(l.laser_class)) {
      e.fail(e.raw("laser_class"), fmt::format("key 'laser_class' = \"{}\" must be one of 1, 1M, 2, 2M, 3R, 3B, 4 "
                                               "(IEC 60825-1)", l.laser_class));
    }
  }
  l.power_options_mw = e.numbers("power_options_mw", 0, 0, true, 1e5, "mW");
  e.finish(l);
  return l;
}

Axis read_axis(Entry& e) {
  Axis a;
  a.id = e.read_id();
  a.vendor = e.string("vendor");
  a.model = e.string("model");
  const std::string kind = e.choice("kind", {"linear", "conveyor", "rotary", "robot"});
  a.kind = kind == "conveyor" ? AxisKind::conveyor
           : kind == "rotary" ? AxisKind::rotary
           : kind == "robot"  ? AxisKind::robot
                              : AxisKind::linear;
  a.max_speed = e.required_number("max_speed", 0, true, 1e5, "mm/s or deg/s");
  a.max_accel = e.required_number("max_accel", 0, true, 1e7, "mm/s^2 or deg/s^2");
  a.repeatability = e.required_number("repeatability", 0, true, 100, "mm or deg");
  a.accuracy = e.number("accuracy", false, 0, true, 100, "mm or deg");
  a.travel = e.required_number("travel", 0, false, 1e5, "mm or deg, 0 = unlimited");
  a.drive = e.optional_string("drive").value_or("");
  a.encoder_resolution = e.number("encoder_resolution", false, 0, true, 100, "mm or deg per count");
  e.finish(a);
  if (a.accuracy && *a.accuracy < a.repeatability) {
    e.fail(e.raw("accuracy"), fmt::format("accuracy = {} is finer than repeatability = {}", *a.accuracy, a.repeatability));
  }
  if (a.kind == AxisKind::linear && a.travel == 0) {
    e.fail(nullptr, "a linear axis needs a positive 'travel'");
  }
  return a;
}

}  // namespace

void Catalog::add_toml(std::string_view kind, std::string_view text, const std::string& file_name) {
  // File kind -> the array-of-tables name each entry uses.
  std::string entry;
  if (kind == "cameras") entry = "camera";
  else if (kind == "lenses") entry = "lens";
  else if (kind == "lasers") entry = "laser";
  else if (kind == "axes") entry = "axis";
  else {
    throw std::invalid_argument(fmt::format("{}: unknown catalogue kind '{}' (cameras, lenses, lasers, axes)",
                                            file_name, kind));
  }

  toml::table root;
  try {
    root = toml::parse(text, file_name);
  } catch (const toml::parse_error& err) {
    throw CatalogError(fmt::format("{}:{}: TOML syntax error: {}", file_name, err.source().begin.line,
                                   err.description()));
  }

  for (const auto& [key, value] : root) {
    if (key.str() != entry) {
      throw CatalogError(fmt::format("{}:{}: unknown key '{}' (a {} file holds only [[{}]] tables)", file_name,
                                     value.source().begin.line, key.str(), kind, entry));
    }
  }
  const toml::node* list = root.get(entry);
  if (!list) return;  // an empty file adds nothing
  const toml::array* array = list->as_array();
  if (!array || !array->is_array_of_tables()) {
    throw CatalogError(fmt::format("{}:{}: '{}' must be an array of tables ([[{}]])", file_name,
                                   list->source().begin.line, entry, entry));
  }

  auto& origins = origin_[entry];
  // Parse the whole file before adding anything, so a failed file leaves the catalogue unchanged.
  std::vector<Camera> cameras;
  std::vector<Lens> lenses;
  std::vector<Laser> lasers;
  std::vector<Axis> axes;
  std::map<std::string, std::string, std::less<>> new_origins;
  for (std::size_t i = 0; i < array->size(); ++i) {
    const toml::table& table = *array->get(i)->as_table();
    Entry e(table, file_name, entry, i);
    std::string id;
    if (entry == "camera") id = cameras.emplace_back(read_camera(e)).id;
    else if (entry == "lens") id = lenses.emplace_back(read_lens(e)).id;
    else if (entry == "laser") id = lasers.emplace_back(read_laser(e)).id;
    else id = axes.emplace_back(read_axis(e)).id;

    const std::string here = e.where(table.get("id"));
    const std::string* first = nullptr;
    if (auto it = origins.find(id); it != origins.end()) first = &it->second;
    if (auto it = new_origins.find(id); it != new_origins.end()) first = &it->second;
    if (first) {
      throw CatalogError(fmt::format("{}: {} '{}': duplicate id (first defined at {})", here, entry, id,
                                     *first));
    }
    new_origins.emplace(id, here);
  }
  origins.merge(new_origins);
  cameras_.insert(cameras_.end(), cameras.begin(), cameras.end());
  lenses_.insert(lenses_.end(), lenses.begin(), lenses.end());
  lasers_.insert(lasers_.end(), lasers.begin(), lasers.end());
  axes_.insert(axes_.end(), axes.begin(), axes.end());
}

}  // namespace lts::catalog
