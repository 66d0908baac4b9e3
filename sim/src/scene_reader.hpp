#pragma once
// The scene's wording on the checked TOML reader (lts::TomlTable, lts/catalog/toml_reader.hpp,
// which the catalogue's loader reads its files on too), private to lts_sim: a section's keys
// taken one by one, each value checked (type, range), errors naming file:line, and the first key
// in the file nobody took refused (Section::finish).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <fmt/format.h>
#include <toml++/toml.h>

#include "lts/catalog/toml_reader.hpp"
#include "lts/sim/scene.hpp"

namespace lts::sim::detail {

struct Ctx {
  std::string file;
  std::filesystem::path dir;

  [[noreturn]] void fail(const toml::node* node, const std::string& msg) const {
    throw InputError(TomlTable::where(file, node) + msg);
  }
};

// A section reader: takes keys one by one, then rejects whatever was not taken.
class Section {
 public:
  Section(const Ctx& ctx, const toml::table& table, std::string name)
      : ctx_(ctx), table_(table, ctx.file), name_(std::move(name)) {}

  const toml::node* find(const char* key) { return table_.take(key); }
  [[noreturn]] void fail(const toml::node* node, const std::string& what) const {
    ctx_.fail(node ? node : &table_.table(), fmt::format("[{}] {}", name_, what));
  }

  double number(const char* key, double fallback, double lo = -INFINITY, double hi = INFINITY,
                bool lo_open = false) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    return check_number(n, key, lo, hi, lo_open);
  }
  std::optional<double> opt_number(const char* key, double lo = -INFINITY, double hi = INFINITY) {
    const toml::node* n = find(key);
    if (!n) return std::nullopt;
    return check_number(n, key, lo, hi, false);
  }
  double check_number(const toml::node* n, const std::string& key, double lo, double hi,
                      bool lo_open) const {
    double v = 0;
    switch (TomlTable::number(*n, lo, lo_open, hi, v)) {
      case TomlTable::Check::ok: return v;
      case TomlTable::Check::wrong_type: fail(n, fmt::format("'{}' must be a number", key));
      case TomlTable::Check::not_finite: fail(n, fmt::format("'{}' must be finite", key));
      case TomlTable::Check::out_of_range: break;
    }
    if (lo_open && hi == INFINITY) fail(n, fmt::format("'{}' must be > {} (got {})", key, lo, v));
    if (hi == INFINITY) fail(n, fmt::format("'{}' must be >= {} (got {})", key, lo, v));
    fail(n, fmt::format("'{}' must be in [{}, {}] (got {})", key, lo, hi, v));
  }
  int integer(const char* key, int fallback, int lo, int hi) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    std::int64_t v = 0;
    switch (TomlTable::integer(*n, lo, hi, v)) {
      case TomlTable::Check::ok: return static_cast<int>(v);
      case TomlTable::Check::wrong_type: fail(n, fmt::format("'{}' must be an integer", key));
      default: fail(n, fmt::format("'{}' must be in [{}, {}] (got {})", key, lo, hi, v));
    }
  }
  std::optional<std::string> string(const char* key) {
    const toml::node* n = find(key);
    if (!n) return std::nullopt;
    auto s = n->as_string();
    if (!s) fail(n, fmt::format("'{}' must be a string", key));
    return s->get();
  }
  // A string that must be one of `allowed` (the first when the key is absent); the error lists them.
  std::string choice(const char* key, std::initializer_list<const char*> allowed) {
    const toml::node* n = table_.table().get(key);
    std::string v = string(key).value_or(*allowed.begin());
    std::string list;
    std::size_t i = 0;
    for (const char* a : allowed) {
      if (v == a) return v;
      list += fmt::format("{}\"{}\"", i == 0 ? "" : i + 1 == allowed.size() ? " or " : ", ", a);
      ++i;
    }
    fail(n, fmt::format("'{}' must be {} (got \"{}\")", key, list, v));
  }
  bool boolean(const char* key, bool fallback) {
    const toml::node* n = find(key);
    if (!n) return fallback;
    auto b = n->as_boolean();
    if (!b) fail(n, fmt::format("'{}' must be true or false", key));
    return b->get();
  }
  std::vector<double> numbers(const toml::node* n, const std::string& key, std::size_t min_len,
                              std::size_t max_len, double lo = -INFINITY, double hi = INFINITY) const {
    auto a = n->as_array();
    if (!a) fail(n, fmt::format("'{}' must be an array of numbers", key));
    if (a->size() < min_len || a->size() > max_len)
      fail(n, min_len == max_len ? fmt::format("'{}' must have {} numbers (got {})", key, min_len, a->size())
                                 : fmt::format("'{}' must have {} to {} numbers (got {})", key, min_len,
                                               max_len, a->size()));
    std::vector<double> out;
    for (const auto& e : *a) out.push_back(check_number(&e, key, lo, hi, false));
    return out;
  }
  std::optional<Eigen::Vector3d> vec3(const char* key, double lo = -INFINITY, double hi = INFINITY) {
    const toml::node* n = find(key);
    if (!n) return std::nullopt;
    // A scalar means the same value on every axis.
    if (n->is_number()) {
      const double v = check_number(n, key, lo, hi, false);
      return Eigen::Vector3d::Constant(v);
    }
    const auto v = numbers(n, key, 3, 3, lo, hi);
    return Eigen::Vector3d(v[0], v[1], v[2]);
  }
  std::filesystem::path path(const char* key) {
    auto s = string(key);
    if (!s) fail(nullptr, fmt::format("'{}' is required", key));
    std::filesystem::path p(*s);
    if (p.is_relative()) p = ctx_.dir / p;
    return p;
  }
  const toml::table& table() const { return table_.table(); }
  const std::string& name() const { return name_; }

  // The first key in the file no reader took is unknown.
  void finish() const {
    const auto unused = table_.unused();
    if (!unused.empty()) ctx_.fail(unused.front().second, fmt::format("[{}] unknown key '{}'", name_, unused.front().first));
  }

 private:
  const Ctx& ctx_;
  TomlTable table_;
  std::string name_;
};

inline const toml::table& as_table(const Ctx& ctx, const toml::node& n, const std::string& name) {
  if (auto t = n.as_table()) return *t;
  ctx.fail(&n, fmt::format("'{}' must be a table", name));
}

inline std::vector<const toml::table*> table_array(const Ctx& ctx, const toml::table& root, const char* key) {
  std::vector<const toml::table*> out;
  const toml::node* n = root.get(key);
  if (!n) return out;
  if (auto t = n->as_table()) {
    out.push_back(t);
    return out;
  }
  auto a = n->as_array();
  if (!a) ctx.fail(n, fmt::format("'{}' must be [[{}]] tables", key, key));
  for (const auto& e : *a) out.push_back(&as_table(ctx, e, key));
  return out;
}

}  // namespace lts::sim::detail
